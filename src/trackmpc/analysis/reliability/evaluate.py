"""The evaluation of a fault-study run against the fault-free run of the same scenario and seed.

:class:`FaultResult` is the outcome of one case: the tracking deviation and its change, the
progress lost, the command-limit violations (:func:`command_violations`), the steps in each
:class:`~trackmpc.interfaces.Status`, the faults the controller reported, whether it stopped
(:func:`began_stopping`, :func:`stop_time`) and whether it recovered (:func:`recovery`) after the
fault cleared, and whether all that is what the case expects.  :data:`TRACKING_STATUSES` are the
statuses that count as tracking.

The cases are in :mod:`trackmpc.analysis.reliability.cases`, the runs in
:mod:`trackmpc.analysis.reliability.study`.
"""

from __future__ import annotations

import math
from collections import Counter
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from trackmpc.analysis.reliability.cases import FaultCase
from trackmpc.interfaces import Status
from trackmpc.io.runlog import RunLog
from trackmpc.model.limits import command_violations as limit_violations
from trackmpc.sim.metrics import compute_metrics, log_limits
from trackmpc.sim.setup import SimulationSetup

__all__ = [
    "TRACKING_STATUSES",
    "FaultResult",
    "began_stopping",
    "command_violations",
    "recovery",
    "stop_time",
]

#: Statuses in which the controller is tracking from a good measurement.
TRACKING_STATUSES = (Status.OK, Status.END_OF_PATH)


@dataclass(frozen=True)
class FaultResult:
    """Outcome of one fault case against the fault-free run.

    Deviations are the tracking (cross-track) deviation of the true position from the path (cm)
    over the whole run; ``*_increase_pct`` is relative to the fault-free run.  ``delay_s`` is the
    progress lost: how far (in reference time) the run ended behind the fault-free run (s).
    ``recovery_s`` is the time from the end of the fault window to the first step from which the
    controller tracked normally (``OK`` / ``END_OF_PATH``) until the end of the run.
    """

    name: str
    description: str
    mean_cm: float
    max_cm: float
    baseline_mean_cm: float
    baseline_max_cm: float
    mean_increase_pct: float
    max_increase_pct: float
    delay_s: float
    violations: int
    status_counts: dict[str, int]
    faults_seen: dict[str, int]
    stopped: bool
    recovered: bool
    recovery_s: float
    expected_faults_seen: bool
    passed: bool
    log: RunLog | None = field(default=None, repr=False, compare=False)
    reference: Any = field(default=None, repr=False, compare=False)
    baseline_log: RunLog | None = field(default=None, repr=False, compare=False)
    fault_window_s: tuple[float, float] = (math.nan, math.nan)


def began_stopping(t: np.ndarray, status: np.ndarray, t_start_s: float) -> bool:
    """A controlled stop (``STOPPING`` or ``STOPPED``) from ``t_start_s`` on (the start-up
    gate's stop, before it, is not the fault's)."""
    return bool(
        np.any(np.isin(status[t >= t_start_s], [Status.STOPPED.value, Status.STOPPING.value]))
    )


def stop_time(t: np.ndarray, status: np.ndarray, t_start_s: float) -> float | None:
    """Time from ``t_start_s`` to the first step at rest (``STOPPED``) from then on (s), or None
    when the controller did not stop (stops of the start-up gate, before ``t_start_s``, are not
    the fault's)."""
    stopped = np.flatnonzero((t >= t_start_s) & (status == Status.STOPPED.value))
    return float(t[stopped[0]] - t_start_s) if stopped.size else None


def recovery(t: np.ndarray, status: np.ndarray, t_end_s: float) -> tuple[bool, float]:
    """Whether and how long after ``t_end_s`` (the fault cleared) the controller tracked normally
    (``OK`` / ``END_OF_PATH``) from some step on until the end: ``(recovered, seconds)``.

    A deadline overrun after the fault is a timing blip of this machine, not the fault, and
    ``TRACKING_LOST`` (reaction ``continue``) is the controller tracking from a good pose a path
    the vehicle cannot follow (a loaded vehicle in a tight turn, also without the fault): both
    count as tracking here; the campaign reports the time lost separately (``lost_s``).
    """
    if not math.isfinite(t_end_s):
        return False, math.nan
    tracking = np.isin(
        status,
        [s.value for s in (*TRACKING_STATUSES, Status.SOLVER_SLOW_PLAN, Status.TRACKING_LOST)],
    )
    after = t >= t_end_s
    if not (np.any(after) and tracking[-1]):
        return False, math.nan
    bad = np.flatnonzero(after & ~tracking)
    first_ok = (bad[-1] + 1) if bad.size else int(np.flatnonzero(after)[0])
    return True, max(0.0, float(t[first_ok] - t_end_s))


def command_violations(log: RunLog) -> int:
    """Steps whose command is non-finite, above the amplitude limit or more than one increment
    from the previous command (from rest at the start) -- stops included, no slack allowance."""
    u = np.stack([log["cmd_v_sl_mps"], log["cmd_v_sr_mps"]], axis=1)
    return int(np.sum(limit_violations(u, log_limits(log))))


def _pct(value: float, base: float) -> float:
    return 100.0 * (value - base) / base if base > 0 else math.nan


@dataclass(frozen=True)
class _Baseline:
    mean_cm: float
    max_cm: float
    final_reference_time_s: float
    log: RunLog


def _tracked_time(log: RunLog) -> float:
    """Reference time the controller tracked at the last step (s)."""
    column = "ctrl_ref_t_s" if "ctrl_ref_t_s" in log.columns else "ref_t_s"
    return float(log[column][-1])


def _evaluate(
    name: str, case: FaultCase, log: RunLog, setup: SimulationSetup, baseline: _Baseline
) -> FaultResult:
    metrics = compute_metrics(log, setup.reference)
    status = np.asarray(log["status"])
    t = np.asarray(log["t_s"])
    faults = [f for f in log["faults"] if f]
    seen = Counter(n for row in faults for n in row.split(";"))
    t_start, t_end = case.window()
    stopped = began_stopping(t, status, t_start)
    recovered, recovery_s = recovery(t, status, t_end)
    in_window = (t >= t_start) & (t < t_end)
    window_faults = {
        n for row, w in zip(log["faults"], in_window) if w and row for n in row.split(";")
    }
    expected_seen = not case.expected_faults or bool(window_faults & set(case.expected_faults))
    violations = command_violations(log)
    passed = (
        violations == 0
        and expected_seen
        and (case.expect_stop is None or case.expect_stop == stopped)
        and (recovered if case.expect_recovery else not recovered)
    )
    mean, peak = metrics.tracking_cm.mean, metrics.tracking_cm.max
    return FaultResult(
        name=name,
        description=case.description,
        mean_cm=mean,
        max_cm=peak,
        baseline_mean_cm=baseline.mean_cm,
        baseline_max_cm=baseline.max_cm,
        mean_increase_pct=_pct(mean, baseline.mean_cm),
        max_increase_pct=_pct(peak, baseline.max_cm),
        delay_s=baseline.final_reference_time_s - _tracked_time(log),
        violations=violations,
        status_counts=dict(Counter(status.tolist())),
        faults_seen=dict(seen),
        stopped=stopped,
        recovered=recovered,
        recovery_s=recovery_s,
        expected_faults_seen=expected_seen,
        passed=passed,
        log=log,
        reference=setup.reference,
        baseline_log=baseline.log,
        fault_window_s=(t_start, t_end),
    )
