"""Fault study: the controller in closed loop under sensor, solver and estimator faults.

Each case of :data:`FAULT_CASES` injects one fault into an otherwise normal run of a scenario
(default ``paper-sim``) and is compared with the fault-free run of the same scenario and seed:

* sensor faults are the simulator's :class:`~trackmpc.sim.sensors.SensorFault` windows
  (GNSS dropout, position jumps, heading flips, IMU spikes, a frozen encoder, repeated /
  out-of-order / jumping timestamps), injected through the scenario's ``sensors.faults``;
* controller-side faults are injected by
  :class:`~trackmpc.analysis.reliability.inject.FaultInjectingController` (forced OCP failure,
  estimator divergence, non-finite measurement fields).

Fault times in the cases are relative: ``t_start_s = 0`` means "at ``fault_start_s``" of
:func:`run_fault_study`.  For every case the study checks the supervisor's reliability rules
(:mod:`trackmpc.control.supervisor.controller`) on every step (finite commands inside the amplitude
limit and the increment limit, stops included) and reports the tracking-deviation cost against the
fault-free run, the steps spent in each :class:`~trackmpc.interfaces.Status`, the fault names the
controller reported, whether the vehicle was brought to a stop and whether it recovered (tracking
again, ``OK``) after the fault cleared.

This module holds the runs (:func:`run_closed_loop`, :func:`run_case`, :func:`run_fault_case`,
:func:`run_fault_study`); the case catalogue is :mod:`~trackmpc.analysis.reliability.cases`, the
evaluation against the fault-free run :mod:`~trackmpc.analysis.reliability.evaluate`, the table
:mod:`~trackmpc.analysis.reliability.report` and the figure :mod:`trackmpc.plots.reliability`.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any

from trackmpc.analysis.reliability.cases import FAULT_CASES, FaultCase
from trackmpc.analysis.reliability.evaluate import (
    FaultResult,
    _Baseline,
    _evaluate,
    _tracked_time,
)
from trackmpc.analysis.reliability.inject import FaultInjectingController
from trackmpc.control.nmpc.controller import TrackingController
from trackmpc.io.runlog import RunLog
from trackmpc.scenario.run import controller_config, run_setup
from trackmpc.scenario.spec import Scenario, build, load_scenario
from trackmpc.sim.metrics import compute_metrics
from trackmpc.sim.setup import SimulationSetup

__all__ = [
    "fault_setup",
    "run_case",
    "run_closed_loop",
    "run_fault_case",
    "run_fault_study",
]


def run_closed_loop(
    setup: SimulationSetup,
    controller_factory: Callable[[SimulationSetup], TrackingController] | None = None,
) -> RunLog:
    """The run pipeline (:func:`trackmpc.scenario.run.run_setup`) with a controller built by
    ``controller_factory(setup)`` (default: the scenario's controller)."""
    controller = controller_factory(setup) if controller_factory is not None else None
    return run_setup(setup, controller).log


def _baseline(setup: SimulationSetup) -> _Baseline:
    log = run_closed_loop(setup)
    m = compute_metrics(log, setup.reference)
    return _Baseline(m.tracking_cm.mean, m.tracking_cm.max, _tracked_time(log), log)


def fault_setup(
    scenario: Scenario | str, seed: int | None, duration_s: float | None, case: FaultCase | None
) -> SimulationSetup:
    """The simulation setup of one fault run: the scenario (name, path or Scenario) with the
    seed and duration when given and the case's sensor faults (None: the fault-free run)."""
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
        baseline = _baseline(fault_setup(scenario, seed, duration_s, None))
    shifted = case.shifted(fault_start_s)
    setup = fault_setup(scenario, seed, duration_s, shifted)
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
    baseline = _baseline(fault_setup(scenario, seed, duration_s, None))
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
