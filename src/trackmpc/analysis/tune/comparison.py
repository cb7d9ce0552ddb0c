"""The result of a comparison of controllers on a set (:class:`SetComparison`, made by
:func:`~trackmpc.analysis.tune.compare.compare_on_set`) and the paired rule that decides who wins.

A controller *wins* an entry against another on an indicator when its mean is lower and the
paired differences favour it in mean *and* median with a two-sided Wilcoxon ``p < alpha``
(default 0.01; at least 6 seeds, and 8 are needed to reach 0.01), and every run of it completed
(stopping early must not look like a smaller error).  An entry that no controller follows -- every
run of every controller failed or stopped before the end -- is reported as such and left out of
the verdict (``followable``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
import pandas as pd

from trackmpc.analysis.campaign.stats import paired_wilcoxon
from trackmpc.analysis.tune.sets import ScenarioSet
from trackmpc.control.registry import ControllerChoice

__all__ = [
    "INDICATORS",
    "PART_INDICATORS",
    "VERDICT_INDICATORS",
    "SetComparison",
    "smallest_p_value",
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
#: Where the lateral deviation is: its mean over the steps in a turn, on the straights and with
#: an RTK-float fix (:class:`~trackmpc.sim.metrics.RunMetrics`), part name -> column.
PART_INDICATORS: dict[str, str] = {
    "turns": "turns_lateral_cm_mean",
    "straights": "straights_lateral_cm_mean",
    "RTK float": "rtk_float_lateral_cm_mean",
}


def smallest_p_value(pairs: int) -> float:
    """The smallest two-sided p-value the paired test can give with ``pairs`` pairs: that of
    differences all of one sign (NaN below the test's 6 pairs)."""
    if pairs < 1:
        return math.nan
    return float(paired_wilcoxon(np.arange(1.0, pairs + 1.0))[0])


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
        :func:`~trackmpc.analysis.campaign.summarise` by entry, baseline = the first label.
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

    def run_mean(self, entry: str, variant: str, column: str) -> float:
        """The mean of a run column over the entry's runs of one controller that finished
        (status ok) and have a finite value; NaN when there are none (or the column is not in
        the runs: a comparison resumed from runs made before the column existed)."""
        r = self.runs
        if column not in r.columns:
            return math.nan
        mine = r[(r["entry"] == entry) & (r["variant"] == variant) & (r["status"] == "ok")]
        values = pd.to_numeric(mine[column], errors="coerce").to_numpy(dtype=float)
        values = values[np.isfinite(values)]
        return float(values.mean()) if values.size else math.nan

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

    def why_not(self, entry: str) -> str:
        """Why the first controller does not beat every other one on ``entry`` in every verdict
        indicator ("" when it does): the entry is not followable, the seeds are too few for any
        ``p < alpha``, or the pairs it ties or loses."""
        if not self.followable(entry):
            return "not followable"
        others = list(self.labels[1:])
        pairs = [self._paired(ind, entry, o) for ind in VERDICT_INDICATORS for o in others]
        n = min((d.size for d in pairs if d is not None), default=0)
        best_p = smallest_p_value(n)
        if not (math.isfinite(best_p) and best_p < self.alpha):
            needed = next((k for k in range(6, 64) if smallest_p_value(k) < self.alpha), None)
            takes = f"it takes >= {needed}" if needed is not None else "no count below 64 can"
            return (
                f"{n} paired seeds cannot give p < {self.alpha:g} (at best {best_p:.2g}); {takes}"
            )
        lost = [
            f"{ind.split('_')[0]} {self.outcome(ind, entry, o).replace('tie', 'ties')} {o}"
            for ind in VERDICT_INDICATORS
            for o in others
            if not self.wins(ind, entry, o)
        ]
        return "; ".join(x.replace(" worse ", " loses to ") for x in lost)

    def verdict(self) -> pd.DataFrame:
        """Per entry: followable, and for each verdict indicator whether the first controller
        beats every other one (module docstring), and the best other controller's label."""
        first = self.labels[0]
        rows = []
        for entry in self.scenario_set.entries:
            row: dict[str, Any] = {"entry": entry.name, "followable": self.followable(entry.name)}
            for ind in VERDICT_INDICATORS:
                others = list(self.labels[1:])
                best = min(
                    others, key=lambda o: self.indicator_mean(entry.name, o, ind), default=None
                )
                row[f"{ind}_best_other"] = best
                row[f"{ind}_wins_all"] = (
                    bool(others)
                    and row["followable"]
                    and all(self.wins(ind, entry.name, o) for o in others)
                )
                row[f"{ind}_{first}"] = self.indicator_mean(entry.name, first, ind)
            rows.append(row)
        return pd.DataFrame(rows)

    def summary_row(self, entry: str, variant: str, indicator: str) -> pd.Series | None:
        """The summary row of one entry, controller and indicator (None if absent)."""
        s = self.summary
        hit = s[(s["entry"] == entry) & (s["variant"] == variant) & (s["indicator"] == indicator)]
        return None if hit.empty else hit.iloc[0]

    def indicator_mean(self, entry: str, variant: str, indicator: str) -> float:
        """The mean of an indicator over the entry's seeds; +inf when missing or not finite
        (so that a missing controller never looks best)."""
        row = self.summary_row(entry, variant, indicator)
        value = math.nan if row is None else float(row["mean"])
        return value if math.isfinite(value) else math.inf
