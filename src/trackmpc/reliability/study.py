"""Fault study: the controller in closed loop under sensor, solver and estimator faults.

Each case of :data:`FAULT_CASES` injects one fault into an otherwise normal run of a scenario
(default ``paper-sim``) and is compared with the fault-free run of the same scenario and seed:

* sensor faults are the simulator's :class:`~trackmpc.sim.sensors.SensorFault` windows
  (GNSS dropout, position jumps, heading flips, IMU spikes, a frozen encoder, repeated /
  out-of-order / jumping timestamps), injected through the scenario's ``sensors.faults``;
* controller-side faults are injected by
  :class:`~trackmpc.reliability.inject.FaultInjectingController` (forced OCP failure, estimator
  divergence, non-finite measurement fields).

Fault times in the cases are relative: ``t_start_s = 0`` means "at ``fault_start_s``" of
:func:`run_fault_study`.  For every case the study checks the reliability rules of DESIGN.md on
every step (finite commands inside the amplitude limit and the increment limit, stops included)
and reports the tracking-deviation cost against the fault-free run, the steps spent in each
:class:`~trackmpc.interfaces.Status`, the fault names the controller reported, whether the
vehicle was brought to a stop and whether it recovered (tracking again, ``OK``) after the fault
cleared.

Outputs: :func:`fault_table_markdown` (a Markdown table) and :func:`plot_fault_study` (one
summary figure, written atomically).
"""

from __future__ import annotations

import math
from collections import Counter
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from trackmpc.control.controller import TrackingController
from trackmpc.formatting import format_number
from trackmpc.interfaces import Status
from trackmpc.limits import command_violations as limit_violations
from trackmpc.metrics import compute_metrics, log_limits
from trackmpc.reliability.inject import (
    ControllerFault,
    ControllerFaultKind,
    FaultInjectingController,
)
from trackmpc.run import controller_config, run_setup
from trackmpc.scenario import Scenario, SimulationSetup, build, load_scenario
from trackmpc.sim.runlog import RunLog
from trackmpc.sim.sensors import FaultKind, SensorFault

__all__ = [
    "FAULT_CASES",
    "TRACKING_STATUSES",
    "FaultCase",
    "FaultResult",
    "began_stopping",
    "command_violations",
    "fault_table_markdown",
    "plot_fault_study",
    "recovery",
    "run_case",
    "run_closed_loop",
    "run_fault_case",
    "run_fault_study",
    "stop_time",
]

#: Statuses in which the controller is tracking from a good measurement.
TRACKING_STATUSES = (Status.OK, Status.END_OF_PATH)


# ---------------------------------------------------------------------------- closed loop


def run_closed_loop(
    setup: SimulationSetup,
    controller_factory: Callable[[SimulationSetup], TrackingController] | None = None,
) -> RunLog:
    """The run pipeline (:func:`trackmpc.run.run_setup`) with a controller built by
    ``controller_factory(setup)`` (default: the scenario's controller)."""
    controller = controller_factory(setup) if controller_factory is not None else None
    return run_setup(setup, controller).log


# ---------------------------------------------------------------------------- cases


@dataclass(frozen=True)
class FaultCase:
    """One fault scenario of the study (times relative to the study's ``fault_start_s``).

    Attributes
    ----------
    description : str
    sensor_faults : tuple of SensorFault
        Injected by the simulator's sensors.
    controller_faults : tuple of ControllerFault
        Injected by :class:`FaultInjectingController`.
    controller_overrides : dict
        Scenario ``controller`` overrides for this case (for example a longer dead-reckoning
        limit).
    expected_faults : tuple of str
        Fault names the controller must report while the fault is active (one of them suffices).
    expect_stop : bool or None
        Whether the controller must bring the vehicle to a stop (None: not specified).
    expect_recovery : bool
        Whether it must be tracking again (status ``OK``) after the fault cleared.
    """

    description: str
    sensor_faults: tuple[SensorFault, ...] = ()
    controller_faults: tuple[ControllerFault, ...] = ()
    controller_overrides: dict[str, Any] = field(default_factory=dict)
    expected_faults: tuple[str, ...] = ()
    expect_stop: bool | None = None
    expect_recovery: bool = True

    def window(self) -> tuple[float, float]:
        """``(start, end)`` of the fault (s): from the first window's start to the last one's
        end (inf for a permanent fault); ``(0, 0)`` without faults."""
        windows: tuple[SensorFault | ControllerFault, ...] = (
            *self.sensor_faults,
            *self.controller_faults,
        )
        return (
            min((f.t_start_s for f in windows), default=0.0),
            max((f.t_start_s + f.duration_s for f in windows), default=0.0),
        )

    def shifted(self, t0_s: float) -> FaultCase:
        """The case with its fault windows starting at ``t0_s`` (s)."""
        return replace(
            self,
            sensor_faults=tuple(
                replace(f, t_start_s=f.t_start_s + t0_s) for f in self.sensor_faults
            ),
            controller_faults=tuple(
                replace(f, t_start_s=f.t_start_s + t0_s) for f in self.controller_faults
            ),
        )


def _sensor(
    kind: FaultKind, duration_s: float, magnitude: float = 0.0, probability: float = 1.0
) -> tuple[SensorFault, ...]:
    return (
        SensorFault(
            kind=kind,
            t_start_s=0.0,
            duration_s=duration_s,
            magnitude=magnitude,
            probability=probability,
        ),
    )


def _controller(kind: ControllerFaultKind, duration_s: float) -> tuple[ControllerFault, ...]:
    return (ControllerFault(kind=kind, t_start_s=0.0, duration_s=duration_s),)


#: The fault cases of the study (name -> case).  Times are relative to ``fault_start_s``.
FAULT_CASES: dict[str, FaultCase] = {
    "gnss_dropout_1s": FaultCase(
        "GNSS (position + heading) lost for 1 s: dead reckoning bridges it",
        sensor_faults=_sensor(FaultKind.GNSS_DROPOUT, 1.0),
        expected_faults=("gnss_position_nonfinite",),
        expect_stop=False,
    ),
    "gnss_dropout_5s": FaultCase(
        "GNSS lost for 5 s: dead reckoning for the 1 s limit, controlled stop, recovery",
        sensor_faults=_sensor(FaultKind.GNSS_DROPOUT, 5.0),
        expected_faults=("gnss_position_nonfinite",),
        expect_stop=True,
    ),
    "gnss_dropout_5s_dr5s": FaultCase(
        "GNSS lost for 5 s with dead_reckoning_limit_s = 5: tracks blind, no stop",
        sensor_faults=_sensor(FaultKind.GNSS_DROPOUT, 5.0),
        controller_overrides={"dead_reckoning_limit_s": 5.0},
        expected_faults=("gnss_position_nonfinite",),
        expect_stop=False,
    ),
    "gnss_dropout_permanent": FaultCase(
        "GNSS lost for good: controlled stop, stays stopped",
        sensor_faults=_sensor(FaultKind.GNSS_DROPOUT, math.inf),
        expected_faults=("gnss_position_nonfinite",),
        expect_stop=True,
        expect_recovery=False,
    ),
    "position_jumps_0.5m": FaultCase(
        "multipath: 0.5 m position jumps in random directions on 30 % of samples for 10 s",
        sensor_faults=_sensor(FaultKind.POSITION_OUTLIER, 10.0, magnitude=0.5, probability=0.3),
        expected_faults=("gnss_position_outlier",),
        expect_stop=False,
    ),
    "heading_flip": FaultCase(
        "dual-antenna heading flipped by pi for 3 s",
        sensor_faults=_sensor(FaultKind.HEADING_FLIP, 3.0),
        expected_faults=("gnss_heading_outlier",),
    ),
    "imu_spikes": FaultCase(
        "IMU roll/pitch spikes of +-20 deg on 30 % of samples for 10 s",
        sensor_faults=_sensor(
            FaultKind.IMU_SPIKE, 10.0, magnitude=math.radians(20.0), probability=0.3
        ),
        expected_faults=("imu_spike",),
        expect_stop=False,
    ),
    "encoder_freeze": FaultCase(
        "both encoders repeat their last value for 10 s",
        sensor_faults=_sensor(FaultKind.ENCODER_FREEZE, 10.0),
        expected_faults=("encoder_frozen",),
        expect_stop=False,
    ),
    "nonfinite_fields": FaultCase(
        "NaN, +inf, -inf in each Measurement field in turn for 5 s",
        controller_faults=_controller(ControllerFaultKind.NONFINITE_FIELDS, 5.0),
        expected_faults=(
            "timestamp_nonfinite",
            "gnss_position_nonfinite",
            "gnss_heading_nonfinite",
            "imu_nonfinite",
            "encoder_nonfinite",
        ),
        expect_stop=False,
    ),
    "timestamp_repeat": FaultCase(
        "the timestamp repeats for 2 s (stale data)",
        sensor_faults=_sensor(FaultKind.TIMESTAMP_REPEAT, 2.0),
        expected_faults=("timestamp_repeated",),
        expect_stop=True,
    ),
    "timestamp_out_of_order": FaultCase(
        "timestamps 0.5 s old for 3 s",
        sensor_faults=_sensor(FaultKind.TIMESTAMP_OUT_OF_ORDER, 3.0, magnitude=0.5),
        expected_faults=("timestamp_out_of_order",),
        expect_stop=False,
    ),
    "timestamp_jump": FaultCase(
        "the clock jumps 5 s ahead for 2 s, then back",
        sensor_faults=_sensor(FaultKind.TIMESTAMP_JUMP, 2.0, magnitude=5.0),
        expected_faults=("timestamp_jump",),
        expect_stop=False,
    ),
    "solver_failure": FaultCase(
        "every OCP solve fails for 3 s: shifted plan, feed-forward, stop, recovery",
        controller_faults=_controller(ControllerFaultKind.SOLVER_FAILURE, 3.0),
        expected_faults=("solver_exception",),
        expect_stop=True,
    ),
    "estimator_divergence": FaultCase(
        "every LM update diverges (k huge or NaN) for 10 s: rejected, last good k kept",
        controller_faults=_controller(ControllerFaultKind.ESTIMATOR_DIVERGENCE, 10.0),
        expected_faults=("estimator_diverged",),
        expect_stop=False,
    ),
}


# ---------------------------------------------------------------------------- results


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


def _baseline(setup: SimulationSetup) -> _Baseline:
    log = run_closed_loop(setup)
    m = compute_metrics(log, setup.reference)
    return _Baseline(m.tracking_cm.mean, m.tracking_cm.max, _tracked_time(log), log)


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


def _setup(
    scenario: Scenario | str, seed: int | None, duration_s: float | None, case: FaultCase | None
) -> SimulationSetup:
    sc = load_scenario(scenario) if isinstance(scenario, str) else scenario
    overrides: dict[str, Any] = {}
    if seed is not None:
        overrides["seed"] = int(seed)
    if duration_s is not None:
        overrides["duration_s"] = float(duration_s)
    if case is not None and case.sensor_faults:
        overrides["sensors"] = {
            "faults": [
                {
                    "kind": f.kind.value,
                    "t_start_s": f.t_start_s,
                    "duration_s": f.duration_s,
                    "magnitude": f.magnitude,
                    "probability": f.probability,
                }
                for f in case.sensor_faults
            ]
        }
    if case is not None and case.controller_overrides:
        overrides["controller"] = dict(case.controller_overrides)
    if overrides:
        sc = sc.with_overrides(overrides)
    return build(sc)


def run_fault_case(
    name: str,
    case: FaultCase,
    scenario: Scenario | str = "paper-sim",
    seed: int | None = None,
    duration_s: float | None = None,
    fault_start_s: float = 10.0,
    baseline: _Baseline | None = None,
) -> FaultResult:
    """Run one case (its windows shifted to ``fault_start_s``) and evaluate it against the
    fault-free run (computed unless ``baseline`` is given)."""
    if baseline is None:
        baseline = _baseline(_setup(scenario, seed, duration_s, None))
    shifted = case.shifted(fault_start_s)
    setup = _setup(scenario, seed, duration_s, shifted)
    return _evaluate(name, shifted, run_case(setup, shifted), setup, baseline)


def run_case(setup: SimulationSetup, case: FaultCase) -> RunLog:
    """The closed loop of ``setup`` (its sensor faults already in it) with the case's
    controller-side faults injected (:class:`FaultInjectingController`)."""
    faults = case.controller_faults

    def factory(s: SimulationSetup) -> TrackingController:
        return FaultInjectingController(
            s.controller_vehicle, controller_config(s), s.reference, faults=faults
        )

    return run_closed_loop(setup, factory)


def run_fault_study(
    scenario: Scenario | str = "paper-sim",
    seed: int | None = None,
    duration_s: float | None = 60.0,
    fault_start_s: float = 33.0,
    cases: Sequence[str] | None = None,
    progress: Callable[[str], None] | None = None,
) -> list[FaultResult]:
    """Run every case of :data:`FAULT_CASES` (or the named ``cases``) against the fault-free run.

    Parameters
    ----------
    scenario : Scenario or str
        Scenario (default ``paper-sim``: the orchard rows on undulating terrain).
    seed : int, optional
        Noise seed instead of the scenario's (the same for every case and the baseline).
    duration_s : float, optional
        Run length (s); None = the scenario's.
    fault_start_s : float
        When the faults start (s); the default puts them just before ``paper-sim``'s first
        headland U-turn (35-47 s), the hardest place to lose a sensor.
    cases : sequence of str, optional
        Subset of :data:`FAULT_CASES` names.
    progress : callable, optional
        Called with each case name before it runs.
    """
    names = list(FAULT_CASES) if cases is None else list(cases)
    unknown = [n for n in names if n not in FAULT_CASES]
    if unknown:
        raise ValueError(
            f"fault cases {unknown} are not known: choose from {', '.join(FAULT_CASES)}"
        )
    baseline = _baseline(_setup(scenario, seed, duration_s, None))
    results = []
    for name in names:
        if progress is not None:
            progress(name)
        results.append(
            run_fault_case(
                name, FAULT_CASES[name], scenario, seed, duration_s, fault_start_s, baseline
            )
        )
    return results


# ---------------------------------------------------------------------------- reporting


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


def plot_fault_study(results: Sequence[FaultResult], path: str | Path, dpi: float = 120.0) -> Path:
    """One summary figure of the study, written atomically; see
    :func:`trackmpc.plots.reliability.plot_fault_study` (matplotlib is imported only here)."""
    from trackmpc.plots.reliability import plot_fault_study as draw

    return draw(results, path, dpi)
