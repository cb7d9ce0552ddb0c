"""Several controllers on one scenario set, with paired statistics: the README's headline table.

:func:`compare_on_set` runs every controller (a registered name or a preset file's choice) on
every entry x seed of a set -- the same runs :func:`~trackmpc.tune.validate` makes, so the same
noise for every controller (common random numbers) -- and summarises each entry with
:func:`trackmpc.campaign.summarise`: per controller and indicator the mean with a 95 % bootstrap
interval, and the paired difference of every controller to the *first* one (the one under test)
with a two-sided Wilcoxon signed-rank p-value over the seeds.

A controller *wins* an entry against another on an indicator when its mean is lower and the
paired differences favour it in mean *and* median with a two-sided Wilcoxon ``p < alpha``
(default 0.01; at least 6 seeds, and 8 are needed to reach 0.01), and every run of it completed
(stopping early must not look like a smaller error).  An entry that no controller follows -- every
run of every controller failed or stopped before the end -- is reported as such and left out of
the verdict (``followable``).

Typical use (the README's test-set table)::

    trackmpc tune --compare adaptive,conventional,improved,docs/tuning/kanayama/preset.yaml \\
        --set test --seeds 20 --workers 2 --deadline-s 1 --out docs/test-set
"""

from __future__ import annotations

import json
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from trackmpc.campaign.stats import paired_wilcoxon, summarise
from trackmpc.errors import TuneError
from trackmpc.fileio import atomic_write_text
from trackmpc.registry import ControllerChoice, resolve
from trackmpc.tune.batch import run_batch, set_batch
from trackmpc.tune.sets import ScenarioSet, load_set

__all__ = [
    "INDICATORS",
    "SetComparison",
    "compare_on_set",
    "comparison_from_runs",
    "comparison_markdown",
    "write_comparison",
]

#: Indicators of the comparison (RunMetrics columns): the paper's two, then the controller's.
INDICATORS: tuple[str, ...] = (
    "lateral_cm_mean",
    "heading_rad_mean",
    "lateral_cm_max",
    "step_ms_median",
    "step_ms_p99",
)
#: The indicators a win is decided on.
VERDICT_INDICATORS: tuple[str, ...] = ("lateral_cm_mean", "heading_rad_mean")


@dataclass(frozen=True)
class SetComparison:
    """Result of :func:`compare_on_set`.

    Attributes
    ----------
    scenario_set : ScenarioSet
    labels : tuple of str
        The controllers' labels, the one under test first.
    choices : tuple of ControllerChoice
    runs : DataFrame
        One row per run: the campaign's result columns plus ``entry`` and ``variant`` (the
        label).
    summary : DataFrame
        :func:`~trackmpc.campaign.summarise` by entry, baseline = the first label.
    alpha : float
        Significance level of a win.
    """

    scenario_set: ScenarioSet
    labels: tuple[str, ...]
    choices: tuple[ControllerChoice, ...]
    runs: pd.DataFrame
    summary: pd.DataFrame
    alpha: float = 0.01

    def followable(self, entry: str) -> bool:
        """Some controller completed some run of ``entry``."""
        runs = self.runs[self.runs["entry"] == entry]
        return bool(((runs["status"] == "ok") & (runs["end_reason"] == "completed")).any())

    def incidents(self) -> pd.DataFrame:
        """Per controller: runs, failed or incomplete runs, runs with a limit violation,
        deadline misses (sums over the set)."""
        r = self.runs
        done = (r["status"] == "ok") & (r["end_reason"] == "completed")
        frame = pd.DataFrame(
            {
                "variant": r["variant"],
                "runs": 1,
                "not_completed": (~done).astype(int),
                "violating_runs": (
                    pd.to_numeric(r["constraint_violations"], errors="coerce").fillna(0) > 0
                ).astype(int),
                "deadline_misses": pd.to_numeric(r["deadline_misses"], errors="coerce").fillna(0),
            }
        )
        out = frame.groupby("variant", sort=False).sum().reindex(list(self.labels))
        return out.reset_index()

    def _paired(self, indicator: str, entry: str, other: str) -> np.ndarray | None:
        """``other - first`` over the seeds both completed; None when a run of the first did
        not complete (stopping early must not look like a smaller error)."""
        first = self.labels[0]
        r = self.runs[self.runs["entry"] == entry]
        done = (r["status"] == "ok") & (r["end_reason"] == "completed")
        mine, theirs = r[r["variant"] == first], r[r["variant"] == other]
        if mine.empty or not bool(done.loc[mine.index].all()):
            return None
        a = pd.Series(
            pd.to_numeric(mine[indicator], errors="coerce").to_numpy(),
            index=mine["seed_index"].to_numpy(),
        )
        ok_theirs = theirs[done.loc[theirs.index]]
        b = pd.Series(
            pd.to_numeric(ok_theirs[indicator], errors="coerce").to_numpy(),
            index=ok_theirs["seed_index"].to_numpy(),
        )
        common = [
            i for i in a.index if i in b.index and math.isfinite(a[i]) and math.isfinite(b[i])
        ]
        return b.loc[common].to_numpy() - a.loc[common].to_numpy()

    def outcome(self, indicator: str, entry: str, other: str) -> str:
        """``"better"`` / ``"worse"`` when the paired differences favour / disfavour the first
        controller in mean and median with a two-sided Wilcoxon ``p < alpha`` (the campaign's
        test: none below 6 pairs), else ``"tie"``; ``"better"`` also needs every run of the
        first completed."""
        d = self._paired(indicator, entry, other)
        if d is None or d.size == 0:
            return "tie"
        p, _ = paired_wilcoxon(d)
        if not (math.isfinite(p) and p < self.alpha):
            return "tie"
        mean, median = float(np.mean(d)), float(np.median(d))
        if mean > 0 and median > 0:
            return "better"
        return "worse" if mean < 0 and median < 0 else "tie"

    def wins(self, indicator: str, entry: str, other: str) -> bool:
        """The first controller beats ``other`` on ``entry`` (:meth:`outcome` is "better")."""
        return self.outcome(indicator, entry, other) == "better"

    def verdict(self) -> pd.DataFrame:
        """Per entry: followable, and for each verdict indicator whether the first controller
        beats every other one (module docstring), and the best other controller's label."""
        first = self.labels[0]
        rows = []
        for entry in self.scenario_set.entries:
            row: dict[str, Any] = {"entry": entry.name, "followable": self.followable(entry.name)}
            for ind in VERDICT_INDICATORS:
                others = list(self.labels[1:])
                best = min(others, key=lambda o: self._mean(entry.name, o, ind), default=None)
                row[f"{ind}_best_other"] = best
                row[f"{ind}_wins_all"] = (
                    bool(others)
                    and row["followable"]
                    and all(self.wins(ind, entry.name, o) for o in others)
                )
                row[f"{ind}_{first}"] = self._mean(entry.name, first, ind)
            rows.append(row)
        return pd.DataFrame(rows)

    def _row(self, entry: str, variant: str, indicator: str) -> pd.Series | None:
        s = self.summary
        hit = s[(s["entry"] == entry) & (s["variant"] == variant) & (s["indicator"] == indicator)]
        return None if hit.empty else hit.iloc[0]

    def _mean(self, entry: str, variant: str, indicator: str) -> float:
        row = self._row(entry, variant, indicator)
        value = math.nan if row is None else float(row["mean"])
        return value if math.isfinite(value) else math.inf


def compare_on_set(
    choices: Sequence[ControllerChoice | str],
    scenario_set: ScenarioSet | str | Path,
    *,
    labels: Sequence[str] | None = None,
    seeds: int | None = None,
    duration_s: float | None = None,
    deadline_s: float | None = None,
    backend: str = "local",
    workers: int = 1,
    scheduler: Any = None,
    alpha: float = 0.01,
    indicators: Sequence[str] = INDICATORS,
    reuse: pd.DataFrame | None = None,
    on_run: Callable[[int, int], None] | None = None,
) -> SetComparison:
    """Run every controller on every entry x seed of a set and summarise (module docstring).

    Parameters
    ----------
    choices : sequence of ControllerChoice or str
        The controllers; the first is the one under test (the baseline of the paired
        differences).
    labels : sequence of str, optional
        Their names in the tables (default: the choices' names); must be unique.
    seeds, duration_s, deadline_s
        As for :func:`~trackmpc.tune.set_batch`.
    alpha : float
        Significance level of a win, in (0, 1).
    reuse : DataFrame, optional
        The ``runs`` of an earlier comparison (``runs.csv``): a controller whose label, name,
        parameters and runs (entries x seeds, duration, deadline) are all there is not run
        again (an interrupted or extended comparison continues).
    """
    sset = scenario_set if isinstance(scenario_set, ScenarioSet) else load_set(scenario_set)
    picked = tuple(ControllerChoice(name=c) if isinstance(c, str) else c for c in choices)
    if len(picked) < 2:
        raise TuneError(
            f"{len(picked)} controller(s) are not enough for a comparison: give at least two"
        )
    names = tuple(labels) if labels is not None else tuple(c.name for c in picked)
    if len(names) != len(picked) or len(set(names)) != len(names):
        raise TuneError(f"labels {list(names)} are not allowed: one unique label per controller")
    if not (0.0 < alpha < 1.0):
        raise TuneError(f"alpha = {alpha!r} is not allowed: it must be in (0, 1)")
    for c in picked:
        resolve(c.name)
    total = 0
    frames = []
    for label, choice in zip(names, picked):
        batch = set_batch(
            sset,
            choice.name,
            choice.params,
            seeds=seeds,
            duration_s=duration_s,
            deadline_s=deadline_s,
        )
        params = _params_key(choice, sset)
        kept = _reusable(reuse, label, choice.name, params, batch, sset)
        if kept is not None:
            frames.append(kept)
            continue
        offset = total
        total += batch.n_runs

        def progress(done: int, _n: int, offset: int = offset) -> None:
            if on_run is not None:
                on_run(offset + done, -1)

        rows = run_batch(
            batch, backend=backend, workers=workers, scheduler=scheduler, run_done=progress
        )
        for entry, entry_rows in zip(sset.entries, rows):
            frames.append(
                pd.DataFrame(
                    [
                        dict(
                            r,
                            entry=entry.name,
                            variant=label,
                            controller=choice.name,
                            params=params,
                        )
                        for r in entry_rows
                    ]
                )
            )
    runs = pd.concat(frames, ignore_index=True)
    summary = summarise(runs, baseline=names[0], indicators=tuple(indicators), by=["entry"])
    return SetComparison(
        scenario_set=sset, labels=names, choices=picked, runs=runs, summary=summary, alpha=alpha
    )


def comparison_from_runs(
    runs: pd.DataFrame,
    choices: Sequence[ControllerChoice],
    labels: Sequence[str],
    scenario_set: ScenarioSet | str | Path,
    *,
    alpha: float = 0.01,
    indicators: Sequence[str] = INDICATORS,
) -> SetComparison:
    """The comparison of runs made earlier (a ``runs.csv``, or several concatenated), for the
    given controllers in this order; the statistics are computed again from the runs."""
    sset = scenario_set if isinstance(scenario_set, ScenarioSet) else load_set(scenario_set)
    names = tuple(labels)
    missing = [n for n in names if n not in set(runs["variant"])]
    if missing:
        raise TuneError(
            f"the runs have no controller(s) {missing}: they have {sorted(set(runs['variant']))}"
        )
    runs = runs[runs["variant"].isin(names)].reset_index(drop=True)
    summary = summarise(runs, baseline=names[0], indicators=tuple(indicators), by=["entry"])
    return SetComparison(
        scenario_set=sset,
        labels=names,
        choices=tuple(choices),
        runs=runs,
        summary=summary,
        alpha=alpha,
    )


def _params_key(choice: ControllerChoice, sset: ScenarioSet) -> str:
    """What a reused run is matched on, as canonical JSON: the choice's parameters, the
    trackmpc version and a digest of the configuration the controller resolves to on the
    set's first entry (so a changed preset is not mistaken for the old one)."""
    import hashlib

    from trackmpc import __version__
    from trackmpc.control.supervisor import describe
    from trackmpc.run import context_for, make_controller, prepare
    from trackmpc.tune.preset import plain

    first = sset.entries[0]
    _, setup = prepare(first.source, overrides=first.overrides)
    try:
        config = describe(make_controller(setup, choice, clock=context_for(setup).clock))
    except Exception:
        config = {"params": None}
    digest = hashlib.sha256(json.dumps(config, sort_keys=True, default=str).encode())
    return json.dumps(
        {
            "params": plain(dict(choice.params)),
            "trackmpc": __version__,
            "config": digest.hexdigest()[:16],
        },
        sort_keys=True,
    )


def _reusable(
    reuse: pd.DataFrame | None, label: str, name: str, params: str, batch: Any, sset: ScenarioSet
) -> pd.DataFrame | None:
    """The earlier rows of this controller if they are exactly the runs of ``batch`` (their
    entries named after this set's)."""
    if (
        reuse is None
        or reuse.empty
        or not {"variant", "controller", "params", "run_id"} <= set(reuse.columns)
    ):
        return None
    rows = reuse[
        (reuse["variant"] == label)
        & (reuse["controller"] == name)
        & (reuse["params"].astype(str) == params)
    ]
    entry_of = {t.run_id: e.name for e, tasks in zip(sset.entries, batch.tasks) for t in tasks}
    if set(rows["run_id"].astype(str)) != set(entry_of) or len(rows) != len(entry_of):
        return None
    rows = rows.copy()
    rows["entry"] = [entry_of[str(i)] for i in rows["run_id"]]
    return rows


def _cell(mean: float, lo: float, hi: float, digits: int) -> str:
    if not math.isfinite(mean):
        return "–"
    ci = f" [{lo:.{digits}f}, {hi:.{digits}f}]" if math.isfinite(lo) else ""
    return f"{mean:.{digits}f}{ci}"


def _p(p: float) -> str:
    if not math.isfinite(p):
        return "n/a"
    return f"{p:.0e}" if p < 1e-3 else f"{p:.3f}"


def comparison_markdown(c: SetComparison) -> str:
    """The comparison as Markdown: one table per indicator (entries x controllers, mean and 95 %
    interval; for every other controller the first one's paired difference and p-value), then
    the verdict and the incidents."""
    first = c.labels[0]
    s = c.summary
    lines = [
        f"# {', '.join(f'`{x}`' for x in c.labels)} on set `{c.scenario_set.name}` "
        f"(role {c.scenario_set.role.value})",
        "",
        f"Seeds per entry: {int(s['n'].max()) if not s.empty else 0} (paired: every "
        "controller ran the same noise).  Cells: mean [95 % bootstrap interval]; "
        f"`{first} vs X`: the relative difference of `{first}`'s mean to X's over the "
        "paired seeds (negative: lower, i.e. better) and the two-sided Wilcoxon "
        "signed-rank p-value.  A **win** needs a lower mean and median of the paired "
        f"differences, p < {c.alpha:g} and every run of `{first}` completed.",
        "",
    ]
    for ind in dict.fromkeys(s["indicator"]):
        digits = 4 if ind.startswith("heading") else (3 if ind.startswith("step") else 2)
        others = c.labels[1:]
        head = ["entry", *c.labels, *(f"{first} vs {o}" for o in others)]
        lines += [f"## `{ind}`", "", "| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
        for entry in c.scenario_set.entries:
            cells = [entry.name + ("" if c.followable(entry.name) else " (not followable)")]
            for label in c.labels:
                row = c._row(entry.name, label, ind)
                cells.append(
                    "–"
                    if row is None
                    else _cell(row["mean"], row["ci_low"], row["ci_high"], digits)
                )
            for o in others:
                row = c._row(entry.name, o, ind)
                if row is None or not math.isfinite(row["diff_mean"]):
                    cells.append("–")
                    continue
                # summarise's diff_pct is (X - first) / first over the pairs; shown here is
                # (first - X) / X over the same pairs
                d = float(row["diff_pct"])
                pct = -100.0 * d / (100.0 + d) if math.isfinite(d) and d != -100.0 else math.nan
                mark = " **win**" if c.wins(ind, entry.name, o) else ""
                cells.append(f"{pct:+.0f} % (p {_p(row['p_value'])}){mark}")
            lines.append("| " + " | ".join(cells) + " |")
        lines.append("")
    lines += _glance(c)
    v = c.verdict()
    lines += [
        "## Verdict",
        "",
        f"Does `{first}` beat every other controller (lower mean, p < {c.alpha:g})?",
        "",
        "| entry | followable | "
        + " | ".join(f"{i}: wins all (best other)" for i in VERDICT_INDICATORS)
        + " |",
        "|---|---|" + "---|" * len(VERDICT_INDICATORS),
    ]
    for record in v.to_dict(orient="records"):
        cells = [record["entry"], "yes" if record["followable"] else "no"]
        for ind in VERDICT_INDICATORS:
            cells.append(
                f"{'yes' if record[f'{ind}_wins_all'] else 'no'} ({record[f'{ind}_best_other']})"
            )
        lines.append("| " + " | ".join(cells) + " |")
    inc = c.incidents()
    lines += [
        "",
        "## Incidents",
        "",
        "| controller | runs | not completed | runs with a limit violation | deadline misses |",
        "|---|---|---|---|---|",
    ]
    for record in inc.to_dict(orient="records"):
        lines.append(
            f"| {record['variant']} | {int(record['runs'])} | "
            f"{int(record['not_completed'])} | {int(record['violating_runs'])} | "
            f"{int(record['deadline_misses'])} |"
        )
    lines += ["", "## Controllers", ""]
    for label, choice in zip(c.labels, c.choices):
        params = f" with `{dict(choice.params)}`" if choice.params else ""
        lines.append(f"- `{label}`: `{choice.name}`{params}")
    return "\n".join(lines) + "\n"


_MARK = {"better": "▼", "worse": "▲", "tie": "="}


def _glance(c: SetComparison) -> list[str]:
    """Means of the verdict indicators, every other controller marked against the first:
    ▼ the first is better, ▲ worse, = no significant difference (:meth:`SetComparison.outcome`)."""
    first = c.labels[0]
    lines = [
        "## At a glance",
        "",
        f"Means over the seeds; ▼ = `{first}` significantly better than that controller, "
        "▲ = significantly worse, = no significant difference (the win rule above, both "
        "ways).",
        "",
    ]
    for ind, digits, head in (
        ("lateral_cm_mean", 2, "lateral (cm)"),
        ("heading_rad_mean", 4, "heading (rad)"),
    ):
        lines += ["| " + " | ".join([head, *c.labels]) + " |", "|---|" + "---:|" * len(c.labels)]
        for entry in c.scenario_set.entries:
            cells = [entry.name]
            for label in c.labels:
                mean = c._mean(entry.name, label, ind)
                text = f"{mean:.{digits}f}" if math.isfinite(mean) else "–"
                cells.append(
                    f"**{text}**"
                    if label == first
                    else f"{text} {_MARK[c.outcome(ind, entry.name, label)]}"
                )
            lines.append("| " + " | ".join(cells) + " |")
        lines.append("")
    return lines


def write_comparison(c: SetComparison, out_dir: str | Path) -> dict[str, Path]:
    """``comparison.md``, ``summary.csv``, ``verdict.csv`` and ``runs.csv`` (atomic)."""
    out = Path(out_dir)
    paths = {
        "report": out / "comparison.md",
        "summary": out / "summary.csv",
        "verdict": out / "verdict.csv",
        "runs": out / "runs.csv",
    }
    atomic_write_text(paths["runs"], c.runs.to_csv(index=False))
    atomic_write_text(paths["summary"], c.summary.to_csv(index=False))
    atomic_write_text(paths["verdict"], c.verdict().to_csv(index=False))
    atomic_write_text(paths["report"], comparison_markdown(c))
    return paths
