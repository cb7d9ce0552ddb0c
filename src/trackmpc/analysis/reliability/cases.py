"""The case catalogue of the fault study: what is injected, when, and what must follow.

A :class:`FaultCase` holds the sensor faults (the simulator's
:class:`~trackmpc.sim.sensors.SensorFault` windows) and the controller-side faults
(:class:`~trackmpc.analysis.reliability.inject.ControllerFault`) of one case, with the fault names
the controller must report and whether it must stop and recover.  :data:`FAULT_CASES` is the study's
catalogue (name -> case).  Times are relative to the study's ``fault_start_s``
(:meth:`FaultCase.shifted` moves them there).

The runs are in :mod:`trackmpc.analysis.reliability.study`, the evaluation in
:mod:`trackmpc.analysis.reliability.evaluate`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from typing import Any

from trackmpc.analysis.reliability.inject import ControllerFault, ControllerFaultKind
from trackmpc.sim.sensors import FaultKind, SensorFault

__all__ = ["FAULT_CASES", "FaultCase"]


@dataclass(frozen=True)
class FaultCase:
    """One fault scenario of the study (times relative to the study's ``fault_start_s``).

    Attributes
    ----------
    description : str
    sensor_faults : tuple of SensorFault
        Injected by the simulator's sensors.
    controller_faults : tuple of ControllerFault
        Injected by :class:`~trackmpc.analysis.reliability.inject.FaultInjectingController`.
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
