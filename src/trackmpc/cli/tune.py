"""``trackmpc tune`` (the scenario sets' command, ``trackmpc sets``, is in
:mod:`trackmpc.cli.sets`)."""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path
from typing import Any

from trackmpc.cli.common import (
    CliError,
    check_variants,
    controller_items,
    fmt,
    get_console,
    progress,
    require_extra,
    results_table,
)
from trackmpc.cli.sets import _sets_table
from trackmpc.cli.sets import cmd_sets as cmd_sets  # importable here

__all__ = ["register"]


def _settings(args: argparse.Namespace, trials: int) -> Any:
    from trackmpc.analysis.tune import StudySettings

    if args.duration is not None and not (math.isfinite(args.duration) and args.duration > 0):
        raise CliError(f"--duration {args.duration} is not allowed: it must be > 0 seconds")
    return StudySettings(
        trials=trials,
        seeds=args.seeds,
        seed=args.seed,
        startup_trials=args.startup_trials,
        prune=not args.no_prune,
        default_trial=not args.no_default_trial,
        duration_s=args.duration,
        deadline_s=args.deadline_s,
        backend=args.backend,
        workers=args.workers,
        scheduler=args.scheduler,
    )


def _objective(args: argparse.Namespace) -> Any:
    from trackmpc.analysis.tune import parse_objective

    reference = None if args.reference.lower() == "none" else args.reference
    if reference is not None:
        check_variants((reference,))
    return parse_objective(
        args.objective,
        reference=reference,
        violation_penalty=args.violation_penalty,
        deadline_penalty=args.deadline_penalty,
        failure_score=args.failure_score,
    )


def _quiet_optuna(verbose: bool) -> None:
    import optuna

    optuna.logging.set_verbosity(optuna.logging.INFO if verbose else optuna.logging.WARNING)


def _trial_line(report: Any) -> str:
    value = "n/a" if report.value is None else f"{report.value:.4g}"
    best = (
        ""
        if report.best_value is None
        else f"  best {report.best_value:.4g} (trial {report.best_number})"
    )
    state = {
        "COMPLETE": "",
        "PRUNED": f"  pruned after {report.entries_done}/{report.entries} entries",
        "FAIL": "  FAILED",
    }.get(report.state, "")
    return f"trial {report.number:3d}  objective {value}{best}{state}  ({report.wall_s:.1f} s)"


def _shown(value: Any) -> str:
    """A parameter value for the best-trial table (floats to 4 significant digits)."""
    if isinstance(value, list):
        return ", ".join(f"{v:.4g}" if isinstance(v, float) else str(v) for v in value)
    return f"{value:.4g}" if isinstance(value, float) else str(value)


def _print_best(console: Any, study: Any) -> None:
    from trackmpc.analysis.tune import importance

    best = study.best_trial
    console.print(
        results_table(
            f"best trial {best.number}: objective {best.value:.4g}",
            ("parameter", "value"),
            ((key, _shown(value)) for key, value in best.user_attrs["params"].items()),
        )
    )
    imp = importance(study)
    if isinstance(imp, str):
        console.print(f"parameter importance: {imp}")
        return
    console.print(
        results_table(
            "parameter importance",
            ("dimension", "importance"),
            ((name, fmt(value, 3)) for name, value in sorted(imp.items(), key=lambda kv: -kv[1])),
        )
    )


def _run_study(args: argparse.Namespace) -> int:
    from trackmpc.analysis.tune import tune

    if not args.controller:
        raise CliError("give the CONTROLLER to tune (or --validate PRESET, or --list-sets)")
    check_variants((args.controller,))
    from trackmpc.analysis.tune.report import STUDY_FILES
    from trackmpc.scenario.preset import is_preset_path, load_preset

    # a preset file: a study of its controller around the preset, starting from it
    preset = is_preset_path(args.controller)
    controller = load_preset(args.controller) if preset else args.controller
    from trackmpc.io.files import OutputFolder

    # a study folder resumes (running again adds trials); a clash with a user's file is
    # refused here, before the first trial
    out = OutputFolder(args.out, resume=True)
    out.claim_all([*STUDY_FILES.values(), *(() if args.storage else ("study.db",))])
    lines = get_console()
    _quiet_optuna(args.verbose)
    with progress(not args.quiet, "trial") as update:
        result = tune(
            controller,
            args.set,
            storage=args.storage,
            out_dir=args.out,
            study_name=args.study_name,
            objective=_objective(args),
            space=args.space,
            settings=_settings(args, args.trials),
            on_trial=None if args.quiet else lambda r: lines.print(_trial_line(r)),
            on_run=lambda done, total: update("runs", done / max(total, 1)),
        )
    console = get_console(stderr=False)
    study = result.study
    if any(t.state.name == "COMPLETE" for t in study.trials):
        _print_best(console, study)
    console.print(f"study {study.study_name}: {len(study.trials)} trials in {result.storage}")
    console.print(f"outputs: {', '.join(str(p) for p in result.outputs.values())}")
    return 0


def _run_validation(args: argparse.Namespace) -> int:
    from trackmpc.analysis.tune import load_preset, validate, validation_table, write_validation
    from trackmpc.analysis.tune.report import VALIDATION_FILES
    from trackmpc.io.files import OutputFolder, to_json_text

    source = Path(args.validate)
    choice: Any = (
        load_preset(source)
        if source.suffix in (".yaml", ".yml") or source.exists()
        else check_variants((args.validate,))[0]
    )
    out = OutputFolder(args.out, overwrite=args.overwrite)
    out.claim_all(VALIDATION_FILES.values())  # a clash with a user's file: refused before a run
    with progress(not args.quiet, "validate") as update:
        result = validate(
            choice,
            args.set,
            objective=_objective(args),
            settings=_settings(args, 0),
            on_run=lambda done, total: update("runs", done / max(total, 1)),
        )
    paths = write_validation(result, out)
    table = validation_table(result)
    if args.json:
        print(
            to_json_text(
                {
                    "controller": result.choice.name,
                    "params": dict(result.choice.params),
                    "set": result.scenario_set.name,
                    "objective": result.value,
                    "entries": table.to_dict(orient="records"),
                }
            )
        )
        return 0
    console = get_console(stderr=False)
    console.print(_validation_console_table(result, table))
    console.print(f"written to {', '.join(str(p) for p in paths.values())}")
    return 0


def _compare_choices(spec: str) -> tuple[list[Any], list[str]]:
    """``a,b,path.yaml`` -> (choices, labels): names checked, presets labelled by their name."""
    items = [x.strip() for x in spec.split(",")]
    if not all(items):
        raise CliError(f"--compare {spec!r} is not allowed: an empty controller in the list")
    return controller_items(items)


def _run_comparison(args: argparse.Namespace) -> int:
    from trackmpc.analysis.tune import compare_on_set, write_comparison
    from trackmpc.analysis.tune.compare_report import COMPARISON_FILES
    from trackmpc.io.files import OutputFolder, to_json_text

    choices, labels = _compare_choices(args.compare)
    out = OutputFolder(
        args.out,
        overwrite=args.overwrite,
        resume=args.resume,
        option_hint="--resume or --overwrite",
    )
    out.claim_all(COMPARISON_FILES.values())  # a clash with a user's file: refused before a run
    runs_file = COMPARISON_FILES["runs"]
    reuse = None
    if args.resume and out.has(runs_file):
        import pandas as pd

        reuse = pd.read_csv(out.root / runs_file, dtype={"run_id": str, "params": str})
    saved: list[str] = []

    def checkpoint(label: str, runs: Any) -> None:  # what --resume continues from
        out.write_text(runs_file, runs.to_csv(index=False))
        saved.append(label)

    try:
        with progress(not args.quiet, "compare") as update:
            result = compare_on_set(
                choices,
                args.set,
                labels=labels,
                seeds=args.seeds,
                duration_s=args.duration,
                deadline_s=args.deadline_s,
                backend=args.backend,
                workers=args.workers,
                scheduler=args.scheduler,
                alpha=args.alpha,
                reuse=reuse,
                on_run=lambda done, total: update("runs", done / total if total else 1.0),
                on_controller=checkpoint,
            )
    except KeyboardInterrupt:
        kept = (
            f"the runs of {', '.join(saved)} are in {out.root / runs_file}; --resume runs "
            "only the others"
            if saved
            else "no controller had finished its runs, so none were saved"
        )
        print(f"trackmpc: interrupted; {kept}", file=sys.stderr)
        return 130
    paths = write_comparison(result, out)
    if args.json:
        print(
            to_json_text(
                {
                    "set": result.scenario_set.name,
                    "controllers": list(result.labels),
                    "verdict": result.verdict().to_dict(orient="records"),
                    "summary": result.summary.to_dict(orient="records"),
                }
            )
        )
        return 0
    console = get_console(stderr=False)
    console.print(_verdict_table(result))
    console.print(f"written to {', '.join(str(p) for p in paths.values())}")
    return 0


def _verdict_table(result: Any) -> Any:
    from rich import box
    from rich.table import Table

    first = result.labels[0]
    out = Table(
        title=f"{first} against {', '.join(result.labels[1:])} on set "
        f"{result.scenario_set.name} (lateral cm / heading rad, mean)",
        box=box.SIMPLE_HEAD,
        pad_edge=False,
    )
    out.add_column("entry", no_wrap=True)
    for label in result.labels:
        out.add_column(label, justify="right")
    out.add_column(f"{first} wins all", justify="right")
    for entry in result.scenario_set.entries:
        cells = [entry.name]
        for label in result.labels:
            lat = result.summary_row(entry.name, label, "lateral_cm_mean")
            hd = result.summary_row(entry.name, label, "heading_rad_mean")
            cells.append(
                f"{fmt(lat['mean'], 2) if lat is not None else '-'} / "
                f"{fmt(hd['mean'], 4) if hd is not None else '-'}"
            )
        wins = [
            result.wins(i, entry.name, o)
            for i in ("lateral_cm_mean", "heading_rad_mean")
            for o in result.labels[1:]
        ]
        cells.append("yes" if all(wins) else f"no: {result.why_not(entry.name)}")
        out.add_row(*cells)
    return out


def _validation_console_table(result: Any, table: Any) -> Any:
    """Entry, load, failed runs, score and each metric as "controller (reference)"."""
    from rich import box
    from rich.table import Table

    from trackmpc.analysis.tune.objective import reference_level

    obj = result.objective
    title = f"{result.choice.name} on set {result.scenario_set.name}: objective {result.value:.4g}"
    if obj.reference:
        title += f" ({obj.reference}: {reference_level(obj):g})"
    out = Table(title=title, box=box.SIMPLE_HEAD, pad_edge=False)
    out.add_column("entry", no_wrap=True)
    for col in ("kg", "failed", "score"):
        out.add_column(col, justify="right")
    for term in obj.terms:
        out.add_column(
            term.metric + (f" ({obj.reference})" if obj.reference else ""), justify="right"
        )
    for row in table.to_dict(orient="records"):
        cells = [
            row["entry"],
            f"{row['payload_kg']:g}",
            f"{row['failed']}/{row['runs']}",
            fmt(row["score"], 3),
        ]
        for term in obj.terms:
            digits = 4 if term.metric.startswith("heading") else 2
            ref = row.get(f"{term.metric} ({obj.reference})")
            cells.append(
                fmt(row[term.metric], digits) + ("" if ref is None else f" ({fmt(ref, digits)})")
            )
        out.add_row(*cells)
    return out


def cmd_tune(args: argparse.Namespace) -> int:
    if args.list_sets:
        get_console(stderr=False).print(_sets_table())
        return 0
    if args.out is None:
        raise CliError("--out DIR is required")
    if args.compare and args.validate:
        raise CliError("--compare and --validate are alternatives: give one")
    if args.compare:
        return _run_comparison(args)
    if args.validate:
        return _run_validation(args)
    require_extra("tune", ("optuna",), "trackmpc tune (a study)")
    return _run_study(args)


def _alpha(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number in (0, 1)") from None
    if not 0.0 < value < 1.0:
        raise argparse.ArgumentTypeError(f"{text!r} is not allowed: a number in (0, 1)")
    return value


def register(sub: argparse._SubParsersAction) -> None:
    """Add this module's commands to the ``trackmpc`` parser."""
    from trackmpc.analysis.tune import DEFAULT_OBJECTIVE

    c = sub.add_parser(
        "tune",
        help="tune a controller's parameters on a scenario set (Optuna), "
        "validate a preset on another set, or compare controllers "
        "on a set",
    )
    c.add_argument(
        "controller",
        metavar="CONTROLLER",
        nargs="?",
        help="any registered controller, module:Class, or a preset file (a study around it)",
    )
    c.add_argument(
        "--set",
        default="tune",
        help="scenario set: built-in name or YAML path (default tune; --validate: any set)",
    )
    c.add_argument("--trials", type=int, default=20, help="trials to add to the study")
    c.add_argument("--seeds", type=int, help="seeds per entry (default: all the set declares)")
    c.add_argument(
        "--objective",
        default=DEFAULT_OBJECTIVE,
        help=f"'[w*]metric + ...' of RunMetrics paths (default {DEFAULT_OBJECTIVE!r})",
    )
    c.add_argument(
        "--reference",
        default="conventional",
        help="controller normalising each entry, or none (default conventional)",
    )
    c.add_argument(
        "--violation-penalty",
        type=float,
        default=1.0,
        help="objective added per limit violation of a run (default 1)",
    )
    c.add_argument(
        "--deadline-penalty",
        type=float,
        default=0.0,
        help="objective added per deadline miss of a run (default 0)",
    )
    c.add_argument(
        "--failure-score",
        type=float,
        default=10.0,
        help="normalised score of a failed run (default 10)",
    )
    c.add_argument("--space", help="search-space YAML (default: the controller's)")
    c.add_argument("--storage", help="Optuna storage URL (default sqlite:///OUT/study.db)")
    c.add_argument("--study-name", help="default CONTROLLER@SET")
    c.add_argument("--seed", type=int, default=0, help="sampler seed")
    c.add_argument(
        "--startup-trials", type=int, default=10, help="random trials before TPE (default 10)"
    )
    c.add_argument("--no-prune", action="store_true", help="never stop a trial early")
    c.add_argument(
        "--no-default-trial",
        action="store_true",
        help="do not start with the controller's default parameters",
    )
    c.add_argument("--duration", type=float, help="shorter runs (s), for quick studies")
    c.add_argument(
        "--deadline-s",
        type=float,
        help="the controllers' step deadline instead of the scenarios' (s); a generous "
        "one (1) keeps results independent of the machine's load",
    )
    c.add_argument(
        "--backend",
        choices=("local", "dask"),
        default="local",
        help="where the trials' runs execute: local processes or Dask",
    )
    c.add_argument("--scheduler", help="dask scheduler address, e.g. tcp://host:8786")
    c.add_argument("--workers", type=int, default=1, help="parallel runs (default 1)")
    c.add_argument("--out", help="output folder (preset.yaml, summary.md, history.png, ...)")
    c.add_argument(
        "--validate",
        metavar="PRESET",
        help="evaluate a preset file (or a controller name) on --set instead",
    )
    c.add_argument(
        "--compare",
        metavar="A,B,...",
        help="run these controllers (names or preset files; the first is the one "
        "under test) on --set and compare them with paired tests instead",
    )
    c.add_argument(
        "--alpha",
        type=_alpha,
        default=0.01,
        help="--compare: significance level of a win (default 0.01)",
    )
    c.add_argument(
        "--resume",
        action="store_true",
        help="--compare: keep the runs of OUT/runs.csv whose controller, parameters "
        "and runs match, run only the others",
    )
    c.add_argument(
        "--overwrite",
        action="store_true",
        help="--validate / --compare: replace the results trackmpc wrote in --out before "
        "(other files are never touched)",
    )
    c.add_argument("--list-sets", action="store_true", help="list the scenario sets and exit")
    c.add_argument(
        "--json", action="store_true", help="--validate / --compare: print one JSON object"
    )
    c.add_argument("--quiet", action="store_true", help="no progress bar")
    c.set_defaults(func=cmd_tune)
