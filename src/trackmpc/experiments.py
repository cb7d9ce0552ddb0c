"""Experiments: compare controller variants, ablate features, reproduce the paper's tables.

* :func:`compare` runs the same scenario (same noise seed, same plant) for each variant and
  tabulates the paper's indicators with the relative change against ``conventional``.
* :func:`ablate` switches each feature of the improved controller on alone over the
  conventional NMPC and off alone from the improved one (features beyond the paper are added to
  the improved one instead), so the table shows where each gain comes from.
* :func:`reproduce` runs paper-sim, field-noload, field-50kg and field-100kg and writes Tables
  3-6 with the paper's numbers beside ours (Markdown and CSV), the run logs and the figures.

Every file is written atomically into an :class:`~trackmpc.fileio.OutputFolder`: a folder that
holds results trackmpc wrote is refused unless ``overwrite=True`` (which removes exactly those
files, never a user's) or ``resume=True`` (which keeps them and skips finished work), so results
are never lost or silently replaced.
"""

from __future__ import annotations

import csv
import io
import logging
import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

from trackmpc import __version__
from trackmpc.control.controller import (
    AttitudeSource,
    ControllerConfig,
    InitialGuess,
    InputReference,
    PredictionModel,
)
from trackmpc.errors import InvalidParameterError, OutputExistsError
from trackmpc.fileio import OutputFolder
from trackmpc.metrics import RunMetrics, compute_metrics
from trackmpc.run import controller_config, prepare, run_setup
from trackmpc.scenario import Scenario
from trackmpc.sim.runlog import RunLog
from trackmpc.sim.setup import SimulationSetup

__all__ = [
    "AblationRow",
    "Comparison",
    "PAPER_TABLES",
    "OutputExistsError",
    "ablate",
    "compare",
    "reproduce",
]

_LOG = logging.getLogger(__name__)

#: The paper's results (Tables 3-6): indicator -> variant -> (mean, std, max).
PAPER_TABLES: dict[str, dict[str, Any]] = {
    "paper-sim": {
        "table": "Table 3 (simulation)",
        "indicators": {
            "tracking_cm": {"improved": (0.76, 0.52, 2.43), "conventional": (1.09, 0.77, 5.91)},
            "heading_rad": {"improved": (0.069, 0.063, 0.44), "conventional": (0.11, 0.097, 0.68)},
            "solve_ms": {"improved": (34.72, 2.94, 59.87), "conventional": (31.87, 7.12, 166.14)},
        },
    },
    "field-noload": {
        "table": "Table 4 (field, no load)",
        "indicators": {
            "lateral_cm": {"improved": (8.43, 5.34, 24.92), "conventional": (8.67, 5.49, 28.51)},
            "longitudinal_cm": {
                "improved": (40.06, 15.52, 68.71),
                "conventional": (41.61, 15.85, 77.01),
            },
            "heading_rad": {"improved": (0.023, 0.02, 0.12), "conventional": (0.032, 0.029, 0.177)},
        },
    },
    "field-50kg": {
        "table": "Table 5 (field, 50 kg)",
        "indicators": {
            "lateral_cm": {
                "improved": (14.86, 10.64, 46.21),
                "conventional": (16.52, 11.24, 49.97),
            },
            "longitudinal_cm": {
                "improved": (14.77, 13.52, 62.17),
                "conventional": (16.91, 14.74, 74.85),
            },
            "heading_rad": {
                "improved": (0.042, 0.11, 0.236),
                "conventional": (0.054, 0.123, 0.257),
            },
        },
    },
    "field-100kg": {
        "table": "Table 6 (field, 100 kg)",
        "indicators": {
            "lateral_cm": {"improved": (12.84, 8.31, 36.36), "conventional": (14.79, 9.07, 40.88)},
            "longitudinal_cm": {
                "improved": (12.45, 8.3, 41.2),
                "conventional": (14.62, 9.16, 47.85),
            },
            "heading_rad": {"improved": (0.05, 0.04, 0.215), "conventional": (0.06, 0.046, 0.253)},
        },
    },
}

_UNITS = {
    "tracking_cm": "Tracking deviation (cm)",
    "lateral_cm": "Lateral deviation (cm)",
    "longitudinal_cm": "Longitudinal deviation (cm)",
    "heading_rad": "Heading deviation (rad)",
    "solve_ms": "Optimisation solve time (ms)",
    "step_ms": "Controller step time (ms)",
}
_UNITS.update(
    {f"measured_{k}": f"{v}, measured" for k, v in list(_UNITS.items()) if not k.endswith("_ms")}
)
_UNITS.update(
    {
        f"true_{k}": f"{v}, true"
        for k, v in list(_UNITS.items())
        if not k.startswith("measured_") and not k.endswith("_ms")
    }
)

#: The paper's field tables (4-6) are what the vehicle's own GNSS/INS measured (there is no
#: other truth in a field), so ours compare the measured deviations with them and add the true
#: lateral and heading deviation (what the simulator knows) below (trackmpc.metrics).
MEASURED_TABLES = frozenset({"field-noload", "field-50kg", "field-100kg"})


@dataclass(frozen=True)
class VariantResult:
    """One variant's run: its log, metrics and wall time."""

    variant: str
    log: RunLog
    metrics: RunMetrics
    wall_s: float


@dataclass(frozen=True)
class Comparison:
    """Result of :func:`compare`."""

    scenario: Scenario
    setup: SimulationSetup
    results: dict[str, VariantResult]
    baseline: str = "conventional"

    def indicator(self, variant: str, name: str) -> dict[str, float]:
        """``{"mean", "std", "max"}`` of an indicator (``solve_ms`` from the solve statistics)."""
        m = self.results[variant].metrics
        if name in ("solve_ms", "step_ms"):
            timing = getattr(m, name)
            return {k: timing[k] for k in ("mean", "std", "p99", "max")}
        stats = getattr(m, name.removeprefix("true_"))
        return {"mean": stats.mean, "std": stats.std, "max": stats.max, "rms": stats.rms}

    def relative_change(self, variant: str, name: str, stat: str = "mean") -> float:
        """(variant - baseline) / baseline in percent."""
        base = self.indicator(self.baseline, name)[stat]
        value = self.indicator(variant, name)[stat]
        return 100.0 * (value - base) / base if base else math.nan

    def to_json(self) -> dict[str, Any]:
        """The ``compare --json`` object (keys fixed by the public contract)."""
        out: dict[str, Any] = {
            "scenario": self.scenario.name,
            "baseline": self.baseline,
            "variants": {},
        }
        for name, res in self.results.items():
            m = res.metrics
            out["variants"][name] = {
                **{
                    k: _stats_dict(getattr(m, k))
                    for k in (
                        "tracking_cm",
                        "lateral_cm",
                        "longitudinal_cm",
                        "heading_rad",
                        "measured_tracking_cm",
                        "measured_lateral_cm",
                        "measured_longitudinal_cm",
                        "measured_heading_rad",
                    )
                },
                "rtk_fixed_fraction": m.rtk_fixed_fraction,
                "solve_ms": {k: m.solve_ms[k] for k in ("mean", "std", "p99", "max")},
                "step_ms": {k: m.step_ms[k] for k in ("mean", "std", "p99", "max")},
                "deadline_misses": m.deadline_misses,
                "constraint_violations": m.constraint_violations,
                "slack_activations": m.slack_activations,
                "smoothness_mps": m.smoothness_mps,
                "end_reason": m.end_reason,
                "warnings": list(res.log.metadata.get("warnings") or ()),
            }
        return out


def _stats_dict(stats: Any) -> dict[str, float]:
    return {"mean": stats.mean, "std": stats.std, "max": stats.max, "rms": stats.rms}


def run_variant(
    setup: SimulationSetup, variant: Any, progress: Callable[[float], None] | None = None
) -> VariantResult:
    """Simulate one variant (anything :func:`trackmpc.run` takes as ``controller``) on a built
    scenario and compute its metrics."""
    result = run_setup(setup, variant, progress=progress)
    return VariantResult(
        variant=result.controller_name, log=result.log, metrics=result.metrics, wall_s=result.wall_s
    )


def compare(
    scenario: Scenario | str,
    variants: tuple[Any, ...] = ("conventional", "improved"),
    seed: int | None = None,
    duration_s: float | None = None,
    progress: Callable[[str, float], None] | None = None,
    baseline: str | None = None,
) -> Comparison:
    """Run each variant on the same scenario, plant and noise seed.

    ``variants`` are controller names (or anything :func:`trackmpc.run` takes); ``baseline`` is
    the variant the changes are computed against (default: ``conventional`` if present, else the
    first).  ``progress(variant, fraction)`` is called while each run proceeds.
    """
    sc, setup = prepare(scenario, seed=seed, duration_s=duration_s)
    results: dict[str, VariantResult] = {}
    for variant in variants:
        label = variant if isinstance(variant, str) else getattr(variant, "name", str(variant))
        cb = (lambda f, n=label: progress(n, f)) if progress is not None else None
        res = run_variant(setup, variant, cb)
        if res.variant in results:
            raise InvalidParameterError(
                f"variants: two controllers are named {res.variant!r}; "
                "give each run a distinct name"
            )
        results[res.variant] = res
    if baseline is None:
        baseline = "conventional" if "conventional" in results else next(iter(results))
    elif baseline not in results:
        raise InvalidParameterError(
            f"baseline = {baseline!r} is not allowed: it must be one of "
            f"the variants run ({', '.join(results)})"
        )
    return Comparison(scenario=sc, setup=setup, results=results, baseline=baseline)


# -- ablation ------------------------------------------------------------------------------------
def _feature_switches() -> dict[
    str,
    tuple[
        Callable[[ControllerConfig], ControllerConfig],
        Callable[[ControllerConfig], ControllerConfig],
        bool,
    ],
]:
    """feature -> (switch on, switch off, part of the paper's improved NMPC)."""
    return {
        "terrain_model": (
            lambda c: replace(c, model=PredictionModel.TERRAIN),
            lambda c: replace(c, model=PredictionModel.PLANAR, attitude=AttitudeSource.MEASURED),
            True,
        ),
        "slip_estimation": (
            lambda c: replace(c, slip_estimation=True),
            lambda c: replace(c, slip_estimation=False, sideslip_compensation=False),
            True,
        ),
        "feedforward": (
            lambda c: replace(
                c, input_reference=InputReference.CURVATURE, initial_guess=InitialGuess.FEEDFORWARD
            ),
            lambda c: replace(
                c, input_reference=InputReference.ZERO, initial_guess=InitialGuess.SHIFTED
            ),
            True,
        ),
        "slip_aware_feedforward": (
            lambda c: replace(
                c,
                input_reference=InputReference.CURVATURE_SLIP_AWARE,
                initial_guess=InitialGuess.FEEDFORWARD,
                slip_estimation=True,
            ),
            lambda c: replace(c, input_reference=InputReference.CURVATURE),
            False,
        ),
        "terrain_preview": (
            lambda c: replace(c, model=PredictionModel.TERRAIN, attitude=AttitudeSource.PREVIEW),
            lambda c: replace(c, attitude=AttitudeSource.MEASURED),
            False,
        ),
        "sideslip_compensation": (
            lambda c: replace(c, sideslip_compensation=True, slip_estimation=True),
            lambda c: replace(c, sideslip_compensation=False),
            False,
        ),
    }


@dataclass(frozen=True)
class AblationRow:
    """One feature: its effect added to conventional and removed from (or added to) improved."""

    feature: str
    in_paper: bool
    alone: RunMetrics  # conventional + feature
    against_improved: RunMetrics  # improved - feature (paper features) or + feature (others)


def ablate(
    scenario: Scenario | str,
    seed: int | None = None,
    duration_s: float | None = None,
    progress: Callable[[str, float], None] | None = None,
) -> tuple[dict[str, RunMetrics], list[AblationRow]]:
    """Feature ablation (module docstring); returns the two base variants' metrics and rows."""
    sc, setup = prepare(scenario, seed=seed, duration_s=duration_s)
    conv = controller_config(setup, "conventional")
    imp = controller_config(setup, "improved")

    def run(config: ControllerConfig, label: str) -> RunMetrics:
        cb = (lambda f: progress(label, f)) if progress is not None else None
        return run_variant(setup, replace(config, name=label), cb).metrics

    bases = {"conventional": run(conv, "conventional"), "improved": run(imp, "improved")}
    rows = []
    for feature, (on, off, in_paper) in _feature_switches().items():
        alone = run(on(conv), f"conventional+{feature}")
        other = run(
            off(imp) if in_paper else on(imp),
            f"improved-{feature}" if in_paper else f"improved+{feature}",
        )
        rows.append(
            AblationRow(feature=feature, in_paper=in_paper, alone=alone, against_improved=other)
        )
    return bases, rows


def ablation_json(
    scenario: str, bases: dict[str, RunMetrics], rows: list[AblationRow]
) -> dict[str, Any]:
    """JSON form of an ablation."""

    def brief(m: RunMetrics) -> dict[str, float]:
        return {
            "tracking_cm_mean": m.tracking_cm.mean,
            "lateral_cm_mean": m.lateral_cm.mean,
            "longitudinal_cm_mean": m.longitudinal_cm.mean,
            "heading_rad_mean": m.heading_rad.mean,
            "solve_ms_mean": m.solve_ms["mean"],
        }

    return {
        "scenario": scenario,
        "base": {k: brief(v) for k, v in bases.items()},
        "features": {
            r.feature: {
                "in_paper": r.in_paper,
                "alone_over_conventional": brief(r.alone),
                "against_improved": brief(r.against_improved),
            }
            for r in rows
        },
    }


# -- reproduce ------------------------------------------------------------------------------------
REPRODUCE_SCENARIOS = ("paper-sim", "field-noload", "field-50kg", "field-100kg")
#: Controllers of ``reproduce``: the paper's two, the recommended preset and the baselines.
REPRODUCE_VARIANTS = (
    "conventional",
    "improved",
    "adaptive",
    "pure-pursuit",
    "stanley",
    "kanayama",
    "mppi",
)
#: Duration of each run in --quick mode (s).
QUICK_DURATION_S = 25.0


def prepare_output(
    out_dir: str | Path, overwrite: bool = False, resume: bool = False
) -> OutputFolder:
    """The output folder ``out_dir`` (created if absent), with its manifest of trackmpc's files.

    A folder that holds results trackmpc wrote is refused unless ``overwrite`` (then exactly
    those files are removed) or ``resume`` (then they are kept); a folder holding only other
    files is used as it is, and those files are never removed or replaced
    (:class:`trackmpc.fileio.OutputFolder`).
    """
    return OutputFolder(out_dir, overwrite=overwrite, resume=resume)


def _fmt(value: float, name: str) -> str:
    if not math.isfinite(value):
        return "n/a"
    return f"{value:.3f}" if name.endswith("heading_rad") else f"{value:.2f}"


def table_rows(comp: Comparison) -> list[dict[str, Any]]:
    """Rows (indicator, variant, ours mean/std/max, paper mean/std/max, change vs baseline)."""
    paper = PAPER_TABLES.get(comp.scenario.name, {}).get("indicators", {})
    names = list(paper) or [
        "tracking_cm",
        "lateral_cm",
        "longitudinal_cm",
        "heading_rad",
        "solve_ms",
    ]
    if "step_ms" not in names:
        names = [*names, "step_ms"]  # every controller's whole step (screen, law, shaping)
    measured = comp.scenario.name in MEASURED_TABLES
    if measured:  # the paper's field numbers are measured ones (MEASURED_TABLES)
        paper = {(f"measured_{k}" if not k.endswith("_ms") else k): v for k, v in paper.items()}
        names = [f"measured_{n}" if not n.endswith("_ms") else n for n in names]
        names = [*names[:-1], "true_lateral_cm", "true_heading_rad", names[-1]]
    rows = []
    for name in names:
        for variant in comp.results:
            ours = comp.indicator(variant, name)
            ref = paper.get(name, {}).get(variant, (math.nan,) * 3)
            change = comp.relative_change(variant, name) if variant != comp.baseline else math.nan
            paper_change = math.nan
            if (
                variant != comp.baseline
                and comp.baseline in paper.get(name, {})
                and variant in paper.get(name, {})
            ):
                b = paper[name][comp.baseline][0]
                paper_change = 100.0 * (paper[name][variant][0] - b) / b
            rows.append(
                {
                    "indicator": name,
                    "variant": variant,
                    "mean": ours["mean"],
                    "std": ours["std"],
                    "max": ours["max"],
                    "paper_mean": ref[0],
                    "paper_std": ref[1],
                    "paper_max": ref[2],
                    "change_pct": change,
                    "paper_change_pct": paper_change,
                }
            )
    return rows


def table_markdown(comp: Comparison) -> str:
    """Markdown table of :func:`table_rows` with a title naming the paper's table."""
    title = PAPER_TABLES.get(comp.scenario.name, {}).get("table", comp.scenario.name)
    lines = [
        f"**{title}** - scenario `{comp.scenario.name}`",
        "",
        "| Indicator | Controller | Mean | Std | Max | Paper mean | Paper std | Paper max "
        f"| Mean change vs {comp.baseline} (ours / paper) |",
        "|---|---|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for r in table_rows(comp):
        name = r["indicator"]
        change = (
            ""
            if not math.isfinite(r["change_pct"])
            else f"{r['change_pct']:+.1f} % / "
            + (f"{r['paper_change_pct']:+.1f} %" if math.isfinite(r["paper_change_pct"]) else "n/a")
        )
        lines.append(
            f"| {_UNITS.get(name, name)} | {r['variant']} | {_fmt(r['mean'], name)} | "
            f"{_fmt(r['std'], name)} | {_fmt(r['max'], name)} | "
            f"{_fmt(r['paper_mean'], name)} | {_fmt(r['paper_std'], name)} | "
            f"{_fmt(r['paper_max'], name)} | {change} |"
        )
    return "\n".join(lines) + "\n"


def table_csv(comp: Comparison) -> str:
    """CSV of :func:`table_rows`."""
    buf = io.StringIO()
    rows = table_rows(comp)
    writer = csv.DictWriter(buf, fieldnames=list(rows[0]))
    writer.writeheader()
    writer.writerows(rows)
    return buf.getvalue()


@dataclass
class ReproduceResult:
    """What :func:`reproduce` produced.

    Attributes
    ----------
    out_dir : Path
    comparisons : dict
        Scenario name -> its :class:`Comparison` (rebuilt from the logs for resumed ones).
    files : list of Path
        Every file written or kept.
    resumed : list of str
        The experiments whose outputs were complete and were not run again (``resume``).
    wall_s : float
    """

    out_dir: Path
    comparisons: dict[str, Comparison] = field(default_factory=dict)
    files: list[Path] = field(default_factory=list)
    resumed: list[str] = field(default_factory=list)
    wall_s: float = 0.0


def _figure_names(name: str) -> tuple[str, ...]:
    if name == "paper-sim":
        return ("fig6_reference.png", "fig7_tracking.png", "fig8_commands.png")
    number = {"field-noload": 9, "field-50kg": 10, "field-100kg": 11}[name]
    return (f"fig{number}_{name}.png",)


def _experiment_files(name: str, variants: tuple[str, ...], figures: bool) -> list[str]:
    """The files one experiment of :func:`reproduce` writes (relative to the folder)."""
    files = [f"logs/{name}_{v}.{ext}" for v in variants for ext in ("parquet", "json")]
    files += [f"{name}_table.md", f"{name}_table.csv", f"{name}_metrics.json"]
    if figures:
        files += [f"figures/{fig}" for fig in _figure_names(name)]
    return files


def _resumed_comparison(
    out: OutputFolder, name: str, variants: tuple[str, ...], duration_s: float | None, figures: bool
) -> Comparison | None:
    """The comparison of an experiment whose outputs are all there (from its logs), else None.

    Logs of another run length (a ``quick`` run resumed as a full one) do not count.
    """
    if not all(out.has(f) for f in _experiment_files(name, variants, figures)):
        return None
    sc, setup = prepare(name, duration_s=duration_s)
    results = {}
    for variant in variants:
        log = RunLog.load(out.root / "logs" / f"{name}_{variant}.parquet")
        if not math.isclose(float(log.metadata.get("duration_s", math.nan)), setup.duration_s):
            return None
        results[variant] = VariantResult(
            variant=variant, log=log, metrics=compute_metrics(log, setup.reference), wall_s=math.nan
        )
    baseline = "conventional" if "conventional" in results else variants[0]
    return Comparison(scenario=sc, setup=setup, results=results, baseline=baseline)


def _write_experiment(out: OutputFolder, comp: Comparison, name: str, figures: bool) -> list[Path]:
    files = []
    for variant, res in comp.results.items():
        files.append(res.log.save(out.claim_log(f"logs/{name}_{variant}.parquet")))
    files.append(out.write_text(f"{name}_table.md", table_markdown(comp)))
    files.append(out.write_text(f"{name}_table.csv", table_csv(comp)))
    files.append(out.write_json(f"{name}_metrics.json", comp.to_json()))
    if figures:
        files += _figures(comp, out, name)
    return files


def reproduce(
    out_dir: str | Path = "results",
    quick: bool = False,
    overwrite: bool = False,
    variants: tuple[str, ...] = REPRODUCE_VARIANTS,
    progress: Callable[[str, float], None] | None = None,
    figures: bool = True,
    resume: bool = False,
) -> ReproduceResult:
    """Run the paper's four experiments and write tables, logs and figures to ``out_dir``.

    ``quick`` shortens every run to :data:`QUICK_DURATION_S`.  ``overwrite`` replaces the
    results trackmpc wrote in ``out_dir`` before (nothing else); ``resume`` keeps them and skips
    each experiment whose files are all there (an interrupted reproduction continues where it
    stopped); the summary is written again from every experiment's table.
    """
    start = time.perf_counter()
    out = prepare_output(out_dir, overwrite, resume)
    result = ReproduceResult(out_dir=out.root)
    duration = QUICK_DURATION_S if quick else None
    mode = f"quick mode: {QUICK_DURATION_S:g} s runs" if quick else "full runs"
    summary = [
        "# trackmpc reproduction of Zeng et al. (2026), Tables 3-6",
        "",
        f"trackmpc {__version__}; {mode}.",
        "",
        "Tables 4-6 compare the deviations the vehicle's own GNSS/INS *measured* (the only "
        "kind a field test has) with the paper's; the *true* lateral and heading "
        "deviations the simulator knows follow them.",
        "",
    ]
    for name in REPRODUCE_SCENARIOS:
        comp = _resumed_comparison(out, name, variants, duration, figures) if resume else None
        if comp is not None:
            result.resumed.append(name)
            result.files += [out.root / f for f in _experiment_files(name, variants, figures)]
            if progress is not None:
                for variant in variants:
                    progress(f"{name} {variant}", 1.0)
        else:
            cb = (lambda v, f, n=name: progress(f"{n} {v}", f)) if progress is not None else None
            comp = compare(name, variants, duration_s=duration, progress=cb)
            result.files += _write_experiment(out, comp, name, figures)
        result.comparisons[name] = comp
        summary += [table_markdown(comp), ""]
    result.wall_s = time.perf_counter() - start
    summary.append(
        f"Wall time: {result.wall_s:.0f} s"
        + (
            f" (resumed: {', '.join(result.resumed)} kept from an earlier run)."
            if result.resumed
            else "."
        )
    )
    result.files.append(out.write_text("summary.md", "\n".join(summary) + "\n"))
    return result


def _figures(comp: Comparison, out: OutputFolder, name: str) -> list[Path]:
    from trackmpc import plots  # matplotlib only when figures are wanted

    # the paper's figures compare its two controllers; the recommended one is drawn beside
    # them (every controller's numbers are in the tables; seven in one figure are unreadable)
    paper_and_ours: tuple[str, ...] = ("conventional", "improved", "adaptive")
    shown: list[str] = [v for v in paper_and_ours if v in comp.results] or list(comp.results)
    logs = {v: comp.results[v].log for v in shown}
    ref = comp.setup.reference
    draw = {
        "fig6_reference.png": lambda p: plots.plot_reference(comp.setup, p),
        "fig7_tracking.png": lambda p: plots.plot_tracking(logs, ref, p),
        "fig8_commands.png": lambda p: plots.plot_commands(logs, p),
    }
    files = []
    for fig in _figure_names(name):
        path = out.claim(f"figures/{fig}")
        files.append(draw[fig](path) if fig in draw else plots.plot_field(logs, ref, path))
    return files
