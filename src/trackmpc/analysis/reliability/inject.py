"""Controller-side fault injection: a forced OCP failure, a diverging slip estimator, non-finite
measurement fields.

:class:`FaultInjectingController` is a :class:`~trackmpc.control.nmpc.controller.TrackingController`
that wraps its OCP solver (forced failure), its slip estimator (forced divergence) or corrupts
the measurement it is given (NaN or inf in every field in turn), each while a
:class:`ControllerFault` window is active.  Production code has no test hooks: the wrapper is
composition around the controller's solver and estimator objects.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, replace
from enum import Enum
from typing import Any

import numpy as np

from trackmpc._validate import FINITE, Choice, Real, Validated, param
from trackmpc.control.nmpc.controller import TrackingController
from trackmpc.control.nmpc.ocp import TrackingOcp
from trackmpc.control.nmpc.presets import ControllerConfig
from trackmpc.control.supervisor.estimate import build_estimator
from trackmpc.estimation.lm import SlipEstimate, StopReason
from trackmpc.interfaces import SENSOR_FIELDS, Command, Measurement
from trackmpc.model.slip_map import SlipMap
from trackmpc.model.vehicle import VehicleParams
from trackmpc.reference import Reference

__all__ = [
    "MEASUREMENT_FIELDS",
    "ControllerFault",
    "ControllerFaultKind",
    "FaultInjectingController",
]

#: Measurement fields corrupted in turn by the ``nonfinite_fields`` injection.
MEASUREMENT_FIELDS = SENSOR_FIELDS
_BAD_VALUES = (math.nan, math.inf, -math.inf)


class ControllerFaultKind(str, Enum):
    """Controller-side faults (see :class:`ControllerFault`)."""

    SOLVER_FAILURE = "solver_failure"
    ESTIMATOR_DIVERGENCE = "estimator_divergence"
    NONFINITE_FIELDS = "nonfinite_fields"


@dataclass(frozen=True, kw_only=True)
class ControllerFault(Validated):
    """A controller-side fault, active for ``t_start_s <= t < t_start_s + duration_s``.

    ``kind``: ``"solver_failure"`` (every OCP solve raises), ``"estimator_divergence"`` (every
    LM update returns a wild, non-physical k; alternately huge and NaN) or
    ``"nonfinite_fields"`` (each measurement gets NaN, +inf or -inf in one field, cycling
    through all fields).  ``t`` is the true time of the step (step index x control period).
    """

    kind: ControllerFaultKind = param(constraint=Choice(ControllerFaultKind))
    t_start_s: float = param(constraint=FINITE)
    duration_s: float = param(constraint=Real(0.0, allow_inf=True))

    def active(self, t_s: float) -> bool:
        return self.t_start_s <= t_s < self.t_start_s + self.duration_s


class _Clock:
    """True time of the current step, shared by the injecting wrappers."""

    def __init__(self) -> None:
        self.t_s = 0.0


class _FailingOcp:
    """Proxy of a TrackingOcp whose ``solve`` raises while a solver-failure fault is active."""

    def __init__(self, inner: Any, faults: Sequence[ControllerFault], clock: _Clock) -> None:
        self._inner, self._faults, self._clock = inner, faults, clock

    def solve(self, *args: Any, **kwargs: Any) -> Any:
        if any(f.active(self._clock.t_s) for f in self._faults):
            raise RuntimeError("injected solver failure")
        return self._inner.solve(*args, **kwargs)

    def __getattr__(self, name: str) -> Any:
        return getattr(self._inner, name)


class _DivergingEstimator:
    """Proxy of a slip estimator (the LM window or the EKF) whose ``update`` diverges while a
    fault is active."""

    def __init__(self, inner: Any, faults: Sequence[ControllerFault], clock: _Clock) -> None:
        self._inner, self._faults, self._clock = inner, faults, clock
        self._count = 0

    def update(self) -> SlipEstimate:
        result = self._inner.update()
        if not any(f.active(self._clock.t_s) for f in self._faults):
            return result
        self._count += 1
        wild = np.full(6, math.nan) if self._count % 2 else np.full(6, 25.0)
        self._inner.k = wild.copy()  # what a diverged LM run leaves behind
        return SlipEstimate(
            k=wild,
            iterations=50,
            cost=math.inf if self._count % 2 else 1e12,
            initial_cost=1.0,
            converged=False,
            reason=StopReason.MAX_ITERATIONS,
            updated=True,
        )

    @property
    def k(self) -> np.ndarray:
        return self._inner.k

    @k.setter
    def k(self, value: np.ndarray) -> None:
        self._inner.k = value

    def __getattr__(self, name: str) -> Any:
        return getattr(self._inner, name)


class FaultInjectingController(TrackingController):
    """A TrackingController with controller-side faults (see :class:`ControllerFault`).

    The faults act by composition: the OCP solver and the slip estimator it is built with are
    wrapped in proxies (injected through the constructor, nothing private is replaced), and the
    measurement is corrupted before it reaches :meth:`TrackingController.step`.  Without faults it
    behaves exactly like its base class.
    """

    def __init__(
        self,
        vehicle: VehicleParams,
        config: ControllerConfig | None = None,
        reference: Reference | None = None,
        *,
        faults: Sequence[ControllerFault] = (),
        **kwargs: Any,
    ) -> None:
        config = config if config is not None else ControllerConfig.improved()
        self.injected = tuple(faults)
        self._fault_time = _Clock()
        slip_map = SlipMap(
            track_gauge_m=vehicle.track_gauge_m, contact_length_m=vehicle.contact_length_m
        )
        solver = [f for f in self.injected if f.kind == "solver_failure"]
        if solver:
            kwargs["ocp"] = _FailingOcp(TrackingOcp(config.ocp, slip_map), solver, self._fault_time)
        divergence = [f for f in self.injected if f.kind == "estimator_divergence"]
        if divergence and config.slip_estimation:
            kwargs["estimator"] = _DivergingEstimator(
                build_estimator(slip_map, config.estimator), divergence, self._fault_time
            )
        super().__init__(vehicle, config, reference, **kwargs)
        self._steps = 0
        self._corrupt = [f for f in self.injected if f.kind == "nonfinite_fields"]
        self._corrupted = 0

    def step(self, measurement: Measurement) -> Command:
        self._fault_time.t_s = self._steps * self.config.period_s
        self._steps += 1
        if isinstance(measurement, Measurement) and any(
            f.active(self._fault_time.t_s) for f in self._corrupt
        ):
            i = self._corrupted
            self._corrupted += 1
            name = MEASUREMENT_FIELDS[i % len(MEASUREMENT_FIELDS)]
            value = _BAD_VALUES[(i // len(MEASUREMENT_FIELDS)) % len(_BAD_VALUES)]
            change: dict[str, Any] = {name: value}
            measurement = replace(measurement, **change)
        return super().step(measurement)
