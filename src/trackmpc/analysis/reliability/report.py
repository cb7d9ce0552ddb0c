"""The fault study's table.

:func:`fault_table_rows` turns the :class:`~trackmpc.analysis.reliability.evaluate.FaultResult`
list of :func:`~trackmpc.analysis.reliability.study.run_fault_study` into rows under
:data:`FAULT_TABLE_HEADER` (the fault-free run first), :func:`fault_table_markdown` into a
Markdown table; the figure is :func:`trackmpc.plots.reliability.plot_fault_study`.
"""

from __future__ import annotations

import math
from collections import Counter
from collections.abc import Sequence

from trackmpc.analysis.reliability.evaluate import FaultResult
from trackmpc.formatting import format_number
from trackmpc.interfaces import Status

__all__ = ["FAULT_TABLE_HEADER", "fault_table_markdown", "fault_table_rows"]


def _cell(value: float, digits: int = 2) -> str:
    """A number of the fault table: ``digits`` decimals, ``-`` for none."""
    return format_number(value, digits, missing="-")


#: Column headers of the fault table (:func:`fault_table_rows`).
FAULT_TABLE_HEADER: tuple[str, ...] = (
    "case",
    "mean dev. (cm)",
    "max dev. (cm)",
    "mean change (%)",
    "max change (%)",
    "delay (s)",
    "violations",
    "stopped",
    "recovered (s after clear)",
    "steps ok/DR/fallback/stop",
    "faults reported",
    "pass",
)


def _change(value: float) -> str:
    """A relative change with its sign (``+20``, ``-9``), ``-`` for none."""
    return _cell(value, 0) if not math.isfinite(value) else f"{value:+.0f}"


def fault_table_rows(results: Sequence[FaultResult]) -> list[list[str]]:
    """The study as table rows under :data:`FAULT_TABLE_HEADER` (the fault-free run first).

    The change columns are relative to the fault-free run (negative: the fault lowered the
    deviation, e.g. because the vehicle stopped on the path).
    """
    rows: list[list[str]] = []
    if results:
        r0 = results[0]
        rows.append(
            [
                "fault-free",
                _cell(r0.baseline_mean_cm),
                _cell(r0.baseline_max_cm),
                "-",
                "-",
                "-",
                "0",
                "-",
                "-",
                "-",
                "-",
                "-",
            ]
        )
    for r in results:
        c = r.status_counts
        ok = c.get("ok", 0) + c.get("end_of_path", 0)
        dr = c.get("dead_reckoning", 0)
        fb = sum(
            c.get(s.value, 0)
            for s in (
                Status.SOLVER_SLOW_PLAN,
                Status.SOLVER_FAILED_PLAN,
                Status.SOLVER_FAILED_FEEDFORWARD,
            )
        )
        stop = c.get("stopping", 0) + c.get("stopped", 0)
        rec = f"yes ({_cell(r.recovery_s, 1)})" if r.recovered else "no"
        top = ", ".join(n for n, _ in Counter(r.faults_seen).most_common(3))
        rows.append(
            [
                r.name,
                _cell(r.mean_cm),
                _cell(r.max_cm),
                _change(r.mean_increase_pct),
                _change(r.max_increase_pct),
                _cell(r.delay_s, 1),
                str(r.violations),
                "yes" if r.stopped else "no",
                rec,
                f"{ok}/{dr}/{fb}/{stop}",
                top,
                "yes" if r.passed else "NO",
            ]
        )
    return rows


def fault_table_markdown(results: Sequence[FaultResult]) -> str:
    """The study as a Markdown table (:func:`fault_table_rows`)."""
    lines = ["| " + " | ".join(FAULT_TABLE_HEADER) + " |", "|" + "---|" * len(FAULT_TABLE_HEADER)]
    lines += ["| " + " | ".join(row) + " |" for row in fault_table_rows(results)]
    return "\n".join(lines) + "\n"
