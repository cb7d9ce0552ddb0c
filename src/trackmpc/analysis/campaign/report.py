"""The report of a campaign folder: ``report.md`` (summary tables, failed runs, distribution
figures), ``summary.csv`` and ``figures/*.png`` (:func:`campaign_report`).

The figures are drawn by the ``figure`` function the caller passes (the CLI passes
:func:`trackmpc.plots.campaign.campaign_distribution_png`); without one the report has tables only.
"""

from __future__ import annotations

import json
import math
import re
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from trackmpc.analysis.campaign.expansion import expand
from trackmpc.analysis.campaign.labels import indicator_label
from trackmpc.analysis.campaign.stats import DEFAULT_INDICATORS, summarise
from trackmpc.analysis.campaign.store import (
    _FIGURES,
    _META,
    _REPORT,
    _RESULTS,
    _SUMMARY,
    _consolidate,
    _spec_from_meta,
    grid_columns,
    load_results,
)
from trackmpc.errors import CampaignError
from trackmpc.formatting import format_number
from trackmpc.io.files import OutputFolder

#: Draws the distribution of one indicator: ``(results of one scenario, grid columns, variants,
#: indicator, title) -> PNG bytes``.
DistributionFigure = Callable[[pd.DataFrame, Sequence[str], Sequence[str], str, str], bytes]

__all__ = ["DistributionFigure", "campaign_report"]


def _num(value: Any) -> str:
    """A number of the report: three significant digits, a dash for none."""
    return format_number(value, 3, significant=True, missing="–")


def _duration(seconds: float) -> str:
    """A duration for the report: seconds below two minutes, else minutes (or hours)."""
    if not math.isfinite(seconds):
        return "–"
    if seconds < 120:
        return f"{seconds:.1f} s"
    if seconds < 7200:
        return f"{seconds / 60:.1f} min"
    return f"{seconds / 3600:.1f} h"


def _md_table(header: Sequence[str], rows: Sequence[Sequence[Any]]) -> str:
    def cell(v: Any) -> str:
        return str(v).replace("|", "\\|").replace("\n", " ")

    lines = [
        "| " + " | ".join(map(cell, header)) + " |",
        "|" + "|".join("---" for _ in header) + "|",
    ]
    lines += ["| " + " | ".join(cell(v) for v in row) + " |" for row in rows]
    return "\n".join(lines)


def _runs_table(runs: pd.DataFrame, grid: Sequence[str], column: str, width: int) -> str:
    """The Markdown table of some runs: which run each is (id, scenario, grid point, variant,
    seed) and its ``column`` (the first ``width`` characters)."""
    return _md_table(
        ["run_id", "scenario", *grid, "variant", "seed", column],
        [
            [
                r["run_id"],
                r["scenario"],
                *(r[k] for k in grid),
                r["variant"],
                r["seed_index"],
                str(r[column])[:width],
            ]
            for _, r in runs.iterrows()
        ],
    )


def _slug(text: str) -> str:
    stem = Path(text).stem if text.endswith((".yaml", ".yml")) else text
    return re.sub(r"[^A-Za-z0-9_.-]+", "_", stem).strip("_") or "scenario"


def campaign_report(
    out_dir: str | Path,
    indicators: Sequence[str] = DEFAULT_INDICATORS,
    figure_indicators: Sequence[str] = ("tracking_cm_mean", "lateral_cm_max", "heading_rad_mean"),
    n_boot: int = 2000,
    seed: int = 0,
    figure: DistributionFigure | None = None,
) -> Path:
    """Write ``report.md`` (summary tables), ``summary.csv`` and, with ``figure``,
    ``figures/*.png``; return the report's path.

    The results come from ``results.parquet`` (consolidated from the run files first if it is
    missing).  The baseline is the spec's (``campaign.json``).  The files join the folder's
    manifest: a report written before is replaced, a file trackmpc did not write (a user's own
    ``report.md``) is refused before any statistics are computed, and never replaced.
    """
    out = OutputFolder(out_dir, resume=True)
    meta: dict[str, Any] = {}
    if (out.root / _META).is_file():  # read, whoever wrote it; only writing needs a claim
        meta = json.loads((out.root / _META).read_text())
    if not (out.root / _RESULTS).is_file():
        if not meta:
            raise CampaignError(f"{out.root} holds no campaign results ({_RESULTS} or {_META})")
        _consolidate(out, expand(_spec_from_meta(meta)))
    df = load_results(out.root)
    if df.empty:
        raise CampaignError(f"{out.root / _RESULTS} has no runs yet")
    grid = grid_columns(df)
    spec_variants = (meta.get("spec") or {}).get("variants") or []
    variants = [v for v in spec_variants if v in set(df["variant"])] + [
        v for v in dict.fromkeys(df["variant"]) if v not in spec_variants
    ]
    baseline = meta.get("baseline") or (
        "conventional" if "conventional" in variants else variants[0]
    )
    if baseline not in variants:
        baseline = variants[0]
    indicators = [i for i in indicators if i in df.columns]
    figs = [i for i in figure_indicators if i in df.columns] if figure is not None else []
    scenarios = list(dict.fromkeys(df["scenario"]))
    ok_df = df[df["status"] == "ok"]
    figures = {
        (scenario, ind): f"{_FIGURES}/{s_i:02d}-{_slug(str(scenario))}-{ind}.png"
        for s_i, scenario in enumerate(scenarios)
        if not ok_df[ok_df["scenario"] == scenario].empty
        for ind in figs
    }
    out.claim_all([_SUMMARY, _REPORT, *figures.values()])  # every clash before any computing
    summary = summarise(df, baseline=baseline, indicators=indicators, n_boot=n_boot, seed=seed)
    out.write_text(_SUMMARY, summary.to_csv(index=False))

    name = meta.get("name") or "campaign"
    n_ok = int((df["status"] == "ok").sum())
    n_failed = len(df) - n_ok
    lines = [f"# Campaign `{name}`", ""]
    if meta.get("description"):
        lines += [str(meta["description"]).strip(), ""]
    expected = meta.get("n_runs")
    n_missed = int((df["deadline_misses"].fillna(0) > 0).sum())
    sessions = [x for x in meta.get("sessions") or [] if isinstance(x, dict)]
    elapsed = sum(float(x.get("wall_s", 0.0)) for x in sessions)
    run_s = float(np.nansum(df["wall_s"].to_numpy(dtype=float)))
    cpu_s = float(np.nansum(df["cpu_s"].to_numpy(dtype=float)))
    timing = (
        f"wall time {_duration(elapsed)}"
        + (f" over {len(sessions)} sessions" if len(sessions) > 1 else "")
        + "; "
        if sessions
        else ""
    )
    timing += f"run time summed over the runs {_duration(run_s)} (CPU {_duration(cpu_s)})"
    grid_text = (
        "; ".join(f"`{k}` = {', '.join(map(str, dict.fromkeys(df[k])))}" for k in grid) or "none"
    )
    lines += [
        (
            f"- runs: {len(df)}{f' of {expected}' if expected else ''} ({n_ok} ok, "
            f"{n_failed} failed); {timing}"
        ),
        f"- scenarios: {', '.join(f'`{s}`' for s in dict.fromkeys(df['scenario']))}",
        f"- grid: {grid_text}",
        f"- variants: {', '.join(f'`{v}`' for v in variants)} (baseline `{baseline}`)",
        f"- seeds per point: {int(df['seed_index'].nunique())}",
        (
            f"- runs with deadline misses: {n_missed} (a missed deadline makes a run's "
            "result depend on the machine's load; all others are reproducible exactly)"
        ),
        "",
    ]
    early = df[
        (df["status"] == "ok") & df["end_reason"].notna() & (df["end_reason"] != "completed")
    ]
    flagged = df[df["warnings"].notna()] if "warnings" in df else df.iloc[:0]
    sections = (
        ("Failed runs", None, df[df["status"] != "ok"], "error", 200),
        ("Runs that ended early", None, early, "end_reason", 200),
        (
            "Runs with plausibility warnings",
            "The simulation watched these runs and found motion worth a look "
            "(`trackmpc.sim.plausibility`: drives that could not follow their command, or "
            "physics gone wrong).",
            flagged,
            "warnings",
            300,
        ),
    )
    for title, intro, runs, column, width in sections:
        if len(runs):
            lines += [f"## {title}", "", *([intro, ""] if intro else [])]
            lines += [_runs_table(runs, grid, column, width), ""]
    method = (
        f"Mean over seeds with a 95 % percentile-bootstrap interval ({n_boot} resamples, "
        f"seed {seed}); Δ = variant − `{baseline}` paired on the seed (same noise), with "
        "its bootstrap interval, the change relative to the baseline's mean, and the "
        "two-sided Wilcoxon signed-rank p-value (none below 6 pairs).  Failed runs are "
        "left out.  Solve and step times are wall-clock measurements of this machine."
    )
    lines += ["## Summary", "", method, ""]
    point_cols = ["scenario", *grid]
    for ind in indicators:
        part = summary[summary["indicator"] == ind]
        lines += [
            f"### `{ind}`",
            "",
            _md_table(
                [*point_cols, "variant", "n", "mean [95 % CI]", "Δ [95 % CI]", "Δ %", "p", "note"],
                [
                    [
                        *(r[c] for c in point_cols),
                        r["variant"],
                        r["n"],
                        f"{_num(r['mean'])} [{_num(r['ci_low'])}, {_num(r['ci_high'])}]",
                        "–"
                        if r["variant"] == baseline
                        else f"{_num(r['diff_mean'])} "
                        f"[{_num(r['diff_ci_low'])}, {_num(r['diff_ci_high'])}]",
                        f"{r['diff_pct']:+.1f}" if math.isfinite(r["diff_pct"]) else "–",
                        _num(r["p_value"]),
                        r["note"] if r["note"] != "baseline" else "",
                    ]
                    for _, r in part.iterrows()
                ],
            ),
            "",
        ]
    if figure is not None and figures:
        caption = (
            "Box plots (median, quartiles, whiskers at 1.5 IQR) with every run as a "
            "dot, per variant; one panel per grid point."
        )
        lines += ["## Distributions", "", caption, ""]
        for (scenario, ind), rel in figures.items():
            sub = ok_df[ok_df["scenario"] == scenario]
            label = indicator_label(ind)
            png = figure(sub, grid, variants, ind, f"{scenario}: {label}")
            out.write_bytes(rel, png)
            lines += [f"![{scenario}: {label}]({rel})", ""]
    return out.write_text(_REPORT, "\n".join(lines).rstrip() + "\n")
