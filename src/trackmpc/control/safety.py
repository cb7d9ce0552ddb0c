"""Measurement screening, dead reckoning and safe command shaping for the tracking controller.

On the vehicle ``TrackingController.step`` must never raise for sensor data and must always
return a finite command inside the amplitude limits (Eq. 21) and the increment limits (Eq. 22)
(DESIGN.md, Reliability rules).  This module holds the pieces that make that true:

* :class:`MeasurementScreen` checks each :class:`~trackmpc.interfaces.Measurement` field by field
  (finite values, timestamps that advance, GNSS innovation gates against the dead-reckoned pose,
  IMU plausibility) and says which parts are usable and which faults it saw;
* :func:`dead_reckon` predicts the pose over one control period with the (slip-corrected)
  kinematic model and the command that was applied;
* :func:`rate_limit` brings any command inside both limits relative to the last applied command;
* :func:`stop_command` decelerates towards standstill within the increment limit.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from trackmpc.interfaces import Measurement
from trackmpc.kinematics import Integrator, discrete_step, wrap_angle
from trackmpc.limits import InputLimits
from trackmpc.slip import SlipMap

__all__ = ["ScreenConfig", "ScreenResult", "MeasurementScreen", "dead_reckon", "rate_limit",
           "stop_command"]


@dataclass(frozen=True, kw_only=True)
class ScreenConfig:
    """Thresholds of the measurement screen.

    Parameters
    ----------
    position_gate_m : float
        A GNSS position further than this from the dead-reckoned pose is an outlier (multipath).
    heading_gate_rad : float
        A heading further than this from the dead-reckoned heading is an outlier (flip).
    gate_reacquire_samples : int
        After this many consecutive gated samples that agree with each other the gate is
        reopened (the vehicle really is there, for example after a long dropout).
    max_attitude_rad : float
        |pitch| or |roll| above this is implausible for the vehicle (IMU spike).
    max_attitude_jump_rad : float
        A change of pitch or roll larger than this within one period is a spike.
    max_track_speed_mps : float
        Encoder speeds above this are implausible.
    timestamp_jump_factor : float
        A timestamp more than this many periods after the previous one is a jump.
    """

    position_gate_m: float = 0.3
    heading_gate_rad: float = 0.5
    gate_reacquire_samples: int = 5
    max_attitude_rad: float = math.radians(35.0)
    max_attitude_jump_rad: float = math.radians(8.0)
    max_track_speed_mps: float = 3.0
    timestamp_jump_factor: float = 3.0

    def __post_init__(self) -> None:
        for name in ("position_gate_m", "heading_gate_rad", "max_attitude_rad",
                     "max_attitude_jump_rad", "max_track_speed_mps", "timestamp_jump_factor"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
                raise ValueError(f"ScreenConfig.{name} = {value!r} is not allowed: it must be a "
                                 "finite number > 0")
        if not (isinstance(self.gate_reacquire_samples, int) and self.gate_reacquire_samples >= 1):
            raise ValueError(f"ScreenConfig.gate_reacquire_samples = "
                             f"{self.gate_reacquire_samples!r} is not allowed: it must be an "
                             "integer >= 1")


@dataclass(frozen=True)
class ScreenResult:
    """What of one measurement may be used.

    Attributes
    ----------
    pose : ndarray, shape (3,) or None
        The measured pose if usable (heading wrapped), else None.
    attitude : ndarray, shape (2,) or None
        ``[pitch, roll]`` if usable.
    track_speeds : ndarray, shape (2,) or None
        Encoder speeds if usable.
    fresh : bool
        The timestamp advanced, so the sample is new information.
    faults : tuple of str
        Names of what was rejected and why.
    """

    pose: np.ndarray | None
    attitude: np.ndarray | None
    track_speeds: np.ndarray | None
    fresh: bool
    faults: tuple[str, ...]


def _finite(*values: float) -> bool:
    try:
        return all(math.isfinite(float(v)) for v in values)
    except (TypeError, ValueError):
        return False


class MeasurementScreen:
    """Field-by-field screening of measurements (stateful: last timestamp, gate counters)."""

    def __init__(self, config: ScreenConfig | None = None, period_s: float = 0.1) -> None:
        self.config = config if config is not None else ScreenConfig()
        self.period_s = period_s
        self._last_t: float | None = None
        self._last_attitude: np.ndarray | None = None
        self._gated: list[np.ndarray] = []

    def reset(self) -> None:
        """Forget all history (the next measurement is accepted without innovation gates)."""
        self._last_t = None
        self._last_attitude = None
        self._gated = []

    def screen(self, m: Measurement, predicted_pose: np.ndarray | None) -> ScreenResult:
        """Screen ``m`` against the dead-reckoned ``predicted_pose`` (None: no gate)."""
        faults: list[str] = []
        fresh = self._check_time(m, faults)
        pose = self._check_pose(m, predicted_pose, faults) if fresh else None
        attitude = self._check_attitude(m, faults)
        speeds = None
        if _finite(m.v_sl_mps, m.v_sr_mps):
            speeds = np.array([m.v_sl_mps, m.v_sr_mps], dtype=float)
            if np.max(np.abs(speeds)) > self.config.max_track_speed_mps:
                faults.append("encoder_implausible")
                speeds = None
        else:
            faults.append("encoder_nonfinite")
        return ScreenResult(pose=pose, attitude=attitude, track_speeds=speeds, fresh=fresh,
                            faults=tuple(faults))

    def _check_time(self, m: Measurement, faults: list[str]) -> bool:
        if not _finite(m.t_s):
            faults.append("timestamp_nonfinite")
            return False
        t = float(m.t_s)
        if self._last_t is not None:
            if t == self._last_t:
                faults.append("timestamp_repeated")
                return False
            if t < self._last_t:
                faults.append("timestamp_out_of_order")
                return False
            if t - self._last_t > self.config.timestamp_jump_factor * self.period_s:
                faults.append("timestamp_jump")
        self._last_t = t
        return True

    def _check_pose(self, m: Measurement, predicted: np.ndarray | None, faults: list[str]
                    ) -> np.ndarray | None:
        if not _finite(m.x_m, m.y_m):
            faults.append("gnss_position_nonfinite")
            return None
        if not _finite(m.theta_rad):
            faults.append("gnss_heading_nonfinite")
            return None
        pose = np.array([m.x_m, m.y_m, wrap_angle(float(m.theta_rad))], dtype=float)
        if predicted is None:
            self._gated = []
            return pose
        jump = math.hypot(pose[0] - predicted[0], pose[1] - predicted[1])
        turn = abs(wrap_angle(pose[2] - predicted[2]))
        if jump <= self.config.position_gate_m and turn <= self.config.heading_gate_rad:
            self._gated = []
            return pose
        faults.append("gnss_position_outlier" if jump > self.config.position_gate_m
                      else "gnss_heading_outlier")
        if self._consistent_after_gate(pose):
            faults.append("gnss_reacquired")
            self._gated = []
            return pose
        return None

    def _consistent_after_gate(self, pose: np.ndarray) -> bool:
        """True once the gated samples have agreed with each other for long enough."""
        if self._gated:
            last = self._gated[-1]
            step = math.hypot(pose[0] - last[0], pose[1] - last[1])
            if step > self.config.position_gate_m or \
                    abs(wrap_angle(pose[2] - last[2])) > self.config.heading_gate_rad:
                self._gated = []
        self._gated.append(pose)
        return len(self._gated) >= self.config.gate_reacquire_samples

    def _check_attitude(self, m: Measurement, faults: list[str]) -> np.ndarray | None:
        if not _finite(m.pitch_rad, m.roll_rad):
            faults.append("imu_nonfinite")
            return None
        att = np.array([m.pitch_rad, m.roll_rad], dtype=float)
        cfg = self.config
        if np.max(np.abs(att)) > cfg.max_attitude_rad or (
                self._last_attitude is not None
                and np.max(np.abs(att - self._last_attitude)) > cfg.max_attitude_jump_rad):
            faults.append("imu_spike")
            return None
        self._last_attitude = att
        return att


def dead_reckon(pose: np.ndarray, u: np.ndarray, slip_map: SlipMap, slip_k: np.ndarray,
                attitude: np.ndarray, dt_s: float) -> np.ndarray:
    """Predict the pose ``dt_s`` ahead with the slip-corrected model (RK4)."""
    icr = slip_map.icr(slip_k, float(u[0]), float(u[1]))
    return discrete_step(pose, u, icr, dt_s, float(attitude[0]), float(attitude[1]),
                         Integrator.RK4)


def rate_limit(u: np.ndarray, last: np.ndarray, limits: InputLimits) -> np.ndarray:
    """Clip ``u`` to the amplitude limits and to one increment from ``last`` (NaN -> last).

    If ``last`` itself lies outside the amplitude limits, the amplitude limit wins.
    """
    u = np.where(np.isfinite(u), u, last)
    v, dv = limits.max_speed_mps, limits.max_increment_mps
    limited = np.clip(u, last - dv, last + dv)
    return np.clip(limited, -v, v)


def stop_command(last: np.ndarray, limits: InputLimits) -> np.ndarray:
    """One step of a controlled stop: towards zero by at most one increment per track."""
    return rate_limit(np.zeros(2), last, limits)
