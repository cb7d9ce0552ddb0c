"""The objective of a study: a weighted sum of run metrics, normalised per scenario, with
penalties.

Terms are :class:`~trackmpc.sim.metrics.RunMetrics` field paths (``lateral_cm.mean``,
``heading_rad.mean``, ``solve_ms.p99``, ``smoothness_mps``; any field added to RunMetrics later
works too) with weights, written ``"lateral_cm.mean + 0.5*heading_rad.mean"``.

Normalisation.  A reference controller (``conventional`` by default) runs every entry of the set
on the same seeds once per study; ``scale[e, m]`` is the mean of metric m over its runs of entry
e.  Each run r of entry e then scores

    score(r) = sum_m w_m * metric_m(r) / scale[e, m]
               + violation_penalty * [r has constraint violations]
               + deadline_penalty * [r missed a deadline]

or ``failure_score`` when the run failed, did not complete (``end_reason != "completed"``) or has
a non-finite term.  An entry's score is the mean over its seeds, and the objective is the
weight-averaged entry score (minimised):

    objective = sum_e W_e * mean_r score(r) / sum_e W_e

so the reference controller scores ``sum_m w_m`` on every entry, whichever the units and however
large the entry's errors: one scenario cannot dominate.  Without a reference (``none``) the
scales are 1 and the objective is the raw weighted metric.  Deadline misses depend on the
machine's load (wall-clock time), so their penalty is 0 unless asked for.
"""

from __future__ import annotations

import math
import re
import typing
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, fields, is_dataclass
from typing import Any, TypeGuard

from trackmpc.errors import TuneError
from trackmpc.sim.metrics import RunMetrics

__all__ = [
    "DEFAULT_OBJECTIVE",
    "Objective",
    "Term",
    "metric_column",
    "parse_objective",
    "reference_level",
]

#: The default objective: mean lateral and mean heading deviation, equally weighted.
DEFAULT_OBJECTIVE = "lateral_cm.mean + heading_rad.mean"

_TERM = re.compile(
    r"^\s*(?:(?P<w>[0-9]*\.?[0-9]+(?:[eE][-+]?[0-9]+)?)\s*\*\s*)?"
    r"(?P<m>[A-Za-z_][A-Za-z0-9_.]*)\s*$"
)


def metric_column(path: str) -> str:
    """The results-table column of a RunMetrics field path (``lateral_cm.mean`` ->
    ``lateral_cm_mean``), after checking the path against :class:`RunMetrics`.

    Raises
    ------
    TuneError
        Naming the allowed fields.
    """
    parts = path.split(".")
    hints = typing.get_type_hints(RunMetrics)
    names = [f.name for f in fields(RunMetrics)]
    if parts[0] not in hints:
        raise TuneError(
            f"objective metric {path!r} is not allowed: {parts[0]!r} is not a run "
            f"metric; choose from {', '.join(names)}"
        )
    kind = hints[parts[0]]
    if is_dataclass(kind):
        subs = [f.name for f in fields(kind)]
        if len(parts) != 2 or parts[1] not in subs:
            raise TuneError(
                f"objective metric {path!r} is not allowed: give {parts[0]}.<{'|'.join(subs)}>"
            )
    elif typing.get_origin(kind) is dict or kind is dict:
        if len(parts) != 2:
            raise TuneError(
                f"objective metric {path!r} is not allowed: give {parts[0]}.<key> "
                "(mean, std, p99, max, median)"
            )
    elif kind not in (int, float) or len(parts) != 1:
        raise TuneError(
            f"objective metric {path!r} is not allowed: {parts[0]!r} is not a number "
            "(or takes no sub-field)"
        )
    return "_".join(parts)


@dataclass(frozen=True)
class Term:
    """One weighted metric of the objective."""

    metric: str  # RunMetrics field path
    weight: float

    @property
    def column(self) -> str:
        """The results-table column of the metric."""
        return metric_column(self.metric)


@dataclass(frozen=True, kw_only=True)
class Objective:
    """Terms, penalties and the reference controller of a study (module docstring).

    Attributes
    ----------
    terms : tuple of Term
    reference : str or None
        The controller whose runs normalise each entry (None: no normalisation).
    violation_penalty : float
        Added to a run's score when it violated an input limit (>= 0).
    deadline_penalty : float
        Added to a run's score when it missed a deadline (>= 0; timing-dependent).
    failure_score : float
        A failed or incomplete run's score (> 0).
    """

    terms: tuple[Term, ...]
    reference: str | None = "conventional"
    violation_penalty: float = 1.0
    deadline_penalty: float = 0.0
    failure_score: float = 10.0

    def __post_init__(self) -> None:
        if not self.terms:
            raise TuneError("an objective needs at least one term")
        for term in self.terms:
            _ = term.column  # checks the metric path
            if not (math.isfinite(term.weight) and term.weight > 0):
                raise TuneError(
                    f"objective weight {term.weight!r} of {term.metric!r} is not "
                    "allowed: it must be a finite number > 0"
                )
        for name in ("violation_penalty", "deadline_penalty"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0):
                raise TuneError(
                    f"Objective.{name} = {value!r} is not allowed: it must be a finite number >= 0"
                )
        if not (math.isfinite(self.failure_score) and self.failure_score > 0):
            raise TuneError(
                f"Objective.failure_score = {self.failure_score!r} is not allowed: it "
                "must be a finite number > 0"
            )

    @property
    def expression(self) -> str:
        """The terms as text (what :func:`parse_objective` reads)."""
        return " + ".join(
            t.metric if t.weight == 1.0 else f"{t.weight:g}*{t.metric}" for t in self.terms
        )

    def to_dict(self) -> dict[str, Any]:
        """Plain data (recorded with a study)."""
        return {
            "expression": self.expression,
            "reference": self.reference,
            "violation_penalty": self.violation_penalty,
            "deadline_penalty": self.deadline_penalty,
            "failure_score": self.failure_score,
        }

    # -- scores ----------------------------------------------------------------------------------
    def scales(self, rows: Sequence[Mapping[str, Any]], entry: str) -> dict[str, float]:
        """Normalisers of one entry from the reference's rows of it (module docstring).

        Raises
        ------
        TuneError
            When the reference failed every run, or a metric's mean is not > 0.
        """
        if self.reference is None:
            return {t.metric: 1.0 for t in self.terms}
        good = [r for r in rows if _completed(r)]
        out: dict[str, float] = {}
        for term in self.terms:
            values = [float(r[term.column]) for r in good if _finite(r.get(term.column))]
            mean = math.fsum(values) / len(values) if values else math.nan
            if not (math.isfinite(mean) and mean > 0):
                raise TuneError(
                    f"the reference controller {self.reference!r} gives {term.metric} = {mean!r} "
                    f"on entry {entry!r} ({len(good)} of {len(rows)} runs completed): it cannot "
                    "normalise it; choose another reference or none"
                )
            out[term.metric] = mean
        return out

    def run_score(self, row: Mapping[str, Any], scales: Mapping[str, float]) -> float:
        """Score of one run (a campaign results row) given its entry's scales."""
        if not _completed(row):
            return self.failure_score
        total = 0.0
        for term in self.terms:
            value = row.get(term.column)
            if not _finite(value):
                return self.failure_score
            total += term.weight * float(value) / scales[term.metric]
        if int(row.get("constraint_violations") or 0) > 0:
            total += self.violation_penalty
        if int(row.get("deadline_misses") or 0) > 0:
            total += self.deadline_penalty
        return total

    def entry_score(self, rows: Sequence[Mapping[str, Any]], scales: Mapping[str, float]) -> float:
        """Mean run score of one entry's rows."""
        if not rows:
            raise TuneError("an entry without runs has no score")
        return math.fsum(self.run_score(r, scales) for r in rows) / len(rows)

    def means(self, rows: Sequence[Mapping[str, Any]]) -> dict[str, float]:
        """Mean of every term's metric over the runs that finished (``status == "ok"``)."""
        out = {}
        for term in self.terms:
            values = [
                float(r[term.column])
                for r in rows
                if r.get("status") == "ok" and _finite(r.get(term.column))
            ]
            out[term.metric] = math.fsum(values) / len(values) if values else math.nan
        return out

    @staticmethod
    def combine(scores: Sequence[float], weights: Sequence[float]) -> float:
        """Weighted mean of entry scores (the objective, or a prefix of it while pruning)."""
        return math.fsum(s * w for s, w in zip(scores, weights)) / math.fsum(weights)


def _finite(value: Any) -> TypeGuard[float]:
    return (
        isinstance(value, (int, float))
        and not isinstance(value, bool)
        and math.isfinite(float(value))
    )


def _completed(row: Mapping[str, Any]) -> bool:
    return row.get("status") == "ok" and row.get("end_reason") == "completed"


def parse_objective(text: str, **options: Any) -> Objective:
    """An :class:`Objective` from ``"metric + w*metric + ..."`` and the keyword options of
    :class:`Objective` (``reference``, penalties).

    Raises
    ------
    TuneError
        For a term that is not ``[weight*]metric.path``.
    """
    if not isinstance(text, str) or not text.strip():
        raise TuneError(
            f"objective {text!r} is not allowed: give metric paths joined by '+', "
            f"e.g. {DEFAULT_OBJECTIVE!r}"
        )
    terms = []
    for part in text.split("+"):
        match = _TERM.match(part)
        if match is None:
            raise TuneError(
                f"objective term {part.strip()!r} is not allowed: write "
                "[weight*]metric.path, e.g. 0.5*heading_rad.mean"
            )
        weight = float(match.group("w")) if match.group("w") else 1.0
        terms.append(Term(metric=match.group("m"), weight=weight))
    return Objective(terms=tuple(terms), **options)


def reference_level(objective: Objective) -> float:
    """The objective value of the reference controller (the sum of the term weights)."""
    return math.fsum(t.weight for t in objective.terms) if objective.reference else math.nan
