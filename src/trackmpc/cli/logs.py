"""``trackmpc replay | identify``, and the MCAP output of ``simulate --mcap``.

Both commands read a log written by ``simulate`` (Parquet/CSV with ``--out``, MCAP with
``--mcap``), by ``trackmpc ros-node --mcap`` or by ``trackmpc ros-sim --mcap``
(:func:`trackmpc.io.mcap.load_log`).
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path
from typing import Any

from trackmpc.cli.common import CliError, check_variants, fmt, get_console, require_extra
from trackmpc.io.files import claim_file, to_json_text

__all__ = ["MCAP_MODULES", "check_mcap_target", "register", "write_run_mcap"]

#: What the ``mcap`` extra brings: MCAP files with ROS 2 message schemas.
MCAP_MODULES = ("mcap", "mcap_ros2")


def check_mcap_target(path: str) -> None:
    """``--mcap PATH`` is usable: a ``.mcap`` name that is not a user's file, and the ``mcap``
    extra installed.

    Checked before any work, so that nothing computed is lost to a refusal afterwards.
    """
    if not path.endswith(".mcap"):
        raise CliError(f"--mcap {path} is not allowed: the file name must end in .mcap")
    require_extra("mcap", MCAP_MODULES, "--mcap")
    claim_file(path)  # joins its folder's manifest; a user's file is refused, never replaced


def write_run_mcap(log: Any, path: str) -> Path:
    """``simulate --mcap``: write a run's log as MCAP with ROS 2 schemas."""
    from trackmpc.io.mcap import write_mcap

    check_mcap_target(path)
    return write_mcap(log, path)


def _load(path: str) -> Any:
    from trackmpc.io.mcap import load_log

    if not Path(path).is_file():
        raise CliError(f"log {path} is not allowed: no such file")
    if path.endswith(".mcap"):
        require_extra("mcap", MCAP_MODULES, f"reading the MCAP log {path}")
    return load_log(path)


def cmd_replay(args: argparse.Namespace) -> int:
    from trackmpc.analysis.replay import replay

    if args.variant:
        check_variants((args.variant,))
    if not (math.isfinite(args.tolerance) and args.tolerance >= 0):
        raise CliError(f"--tolerance {args.tolerance} is not allowed: it must be >= 0 m/s")
    report = replay(_load(args.log), controller=args.variant, tolerance_mps=args.tolerance)
    summary = report.summary()
    if args.json:
        print(to_json_text(summary))
        return 0
    console = get_console(stderr=False)
    console.print(
        f"replayed {summary['steps']} steps of {args.log} through "
        f"[bold]{summary['controller']}[/] (open loop)"
    )
    if summary["identical"]:
        console.print("  every command is identical to the recorded one")
    else:
        first = summary["first_divergence_t_s"]
        console.print(
            f"  {summary['diverging_steps']} steps differ by more than "
            f"{fmt(args.tolerance, 3)} m/s; first at "
            f"{'-' if first is None else fmt(first, 1)} s"
        )
        for track in ("left", "right"):
            d = summary[f"{track}_mps"]
            console.print(
                f"  {track} track: max |difference| {fmt(d['max'], 4)} m/s, RMS "
                f"{fmt(d['rms'], 4)} m/s"
            )
        console.print(
            f"  status differs in {summary['status_mismatches']} steps; max |k "
            f"difference| {fmt(summary['max_abs_k_difference_m'], 4)} m"
        )
    if summary["timing_dependent_steps"]:
        console.print(
            f"  {summary['timing_dependent_steps']} steps missed a deadline "
            "(recorded or replayed): they depend on the machine's timing"
        )
    for note in summary["notes"]:
        console.print(f"  note: {note}")
    return 0


def _slip_map(log: Any) -> Any:
    """The Eq. 5 map of the vehicle the log was made with (Table 1 when it does not say)."""
    from trackmpc.analysis.replay import setup_from_log
    from trackmpc.model.slip_map import SlipMap

    if not isinstance(log.metadata.get("spec"), dict):
        return SlipMap()
    vehicle = setup_from_log(log).controller_vehicle
    return SlipMap(track_gauge_m=vehicle.track_gauge_m, contact_length_m=vehicle.contact_length_m)


def cmd_identify(args: argparse.Namespace) -> int:
    import yaml

    from trackmpc.estimation.identify import ErrorBars, IdentifyConfig, identify_slip
    from trackmpc.estimation.prior import prior_to_yaml
    from trackmpc.plots.identification import fit_figure

    log = _load(args.log)
    for path in (args.out, args.plot):  # a clash with a user's file is refused before the fit
        if path:
            claim_file(path)
    bars = ErrorBars.JACOBIAN if args.bootstrap == 0 else ErrorBars.BOOTSTRAP
    config = IdentifyConfig(
        window_samples=args.window,
        bootstrap_samples=args.bootstrap,
        confidence=args.confidence,
        seed=args.seed,
        error_bars=bars,
    )
    result = identify_slip(log, config, _slip_map(log), labels=args.labels)
    text = prior_to_yaml(result, args.out)
    if args.plot:
        fit_figure(result, log).savefig(args.plot, dpi=120)
    if args.json:
        print(to_json_text(yaml.safe_load(text)))
        return 0
    from rich.table import Table

    fit = result.overall
    table = Table(title=f"slip map k1..k6 (Eq. 5) from {fit.windows} windows of {args.log}")
    for col in ("parameter", "k (m)", "std (m)", f"{100 * config.confidence:g} % interval"):
        table.add_column(col, justify="left" if col == "parameter" else "right")
    for i in range(6):
        table.add_row(
            f"k{i + 1}",
            fmt(fit.k[i], 4),
            fmt(fit.std[i], 4),
            f"[{fmt(fit.ci_low[i], 4)}, {fmt(fit.ci_high[i], 4)}]",
        )
    console = get_console(stderr=False)
    console.print(table)
    console.print(
        f"RMS position residual {fmt(100 * fit.rms_position_m, 2)} cm (ideal geometry "
        f"{fmt(100 * fit.ideal_rms_position_m, 2)} cm), heading "
        f"{fmt(math.degrees(fit.rms_heading_rad), 3)} deg (ideal "
        f"{fmt(math.degrees(fit.ideal_rms_heading_rad), 3)} deg)"
    )
    for label, seg in result.segments.items():
        console.print(
            f"segment {label}: k = [{', '.join(fmt(v, 4) for v in seg.k)}] over "
            f"{seg.windows} windows"
        )
    if args.out:
        console.print(f"prior written to {args.out} (ros-node --slip-prior {args.out})")
    if args.plot:
        console.print(f"goodness-of-fit figure written to {args.plot}")
    return 0


def register(sub: Any) -> None:
    """Add this module's commands to the ``trackmpc`` parser."""
    c = sub.add_parser(
        "replay",
        help="feed a log's measurements through a controller open "
        "loop and compare its commands with the recorded ones",
    )
    c.add_argument("log", metavar="LOG", help=".mcap, .parquet or .csv run log")
    c.add_argument("--variant", help="controller to replay with (default: the recorded one)")
    c.add_argument(
        "--tolerance",
        type=float,
        default=0.0,
        help="a step diverges when a track differs by more than this (m/s)",
    )
    c.add_argument("--json", action="store_true", help="print one JSON object")
    c.set_defaults(func=cmd_replay)
    c = sub.add_parser(
        "identify",
        help="offline fit of the slip map k1..k6 from a log, with "
        "confidence intervals, as a YAML prior",
    )
    c.add_argument("log", metavar="LOG", help=".mcap, .parquet or .csv run log")
    c.add_argument("--out", help="write the YAML slip prior here")
    c.add_argument("--plot", help="write the goodness-of-fit figure here (.png, .pdf, .svg)")
    c.add_argument(
        "--labels",
        help="column with a segment label per row (default: 'segment' if the log has it)",
    )
    c.add_argument("--window", type=int, default=50, help="samples per window (default 50)")
    c.add_argument(
        "--bootstrap", type=int, default=1000, help="bootstrap replicates (0: Jacobian error bars)"
    )
    c.add_argument(
        "--confidence",
        type=float,
        default=0.95,
        help="confidence level of the intervals (default 0.95)",
    )
    c.add_argument("--seed", type=int, default=0, help="seed of the bootstrap")
    c.add_argument("--json", action="store_true", help="print one JSON object")
    c.set_defaults(func=cmd_identify)
