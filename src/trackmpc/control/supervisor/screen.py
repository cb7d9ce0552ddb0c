"""Measurement screening, dead reckoning and safe command shaping for the tracking controller.

On the vehicle ``TrackingController.step`` must never raise for sensor data and must always
return a finite command inside the amplitude limits (Eq. 21) and the increment limits (Eq. 22).
This module holds the pieces that make that true:

* :class:`MeasurementScreen` checks each :class:`~trackmpc.interfaces.Measurement` field by field
  (finite values, advancing timestamps, GNSS innovation gates against the dead-reckoned pose, IMU
  plausibility, frozen encoders) and says which parts are usable and which faults it saw;
* :func:`dead_reckon` predicts the pose over one control period with the (slip-corrected)
  kinematic model and the command that was applied;
* :func:`rate_limit` brings any command inside both limits relative to the last applied command;
* :func:`stop_command` decelerates towards standstill within the increment limit.

Gates: no fault may lock the controller out for good, and no single bad sample is taken as the
truth. A GNSS position (m) or heading (rad) outside its gate around the dead-reckoned pose, a stale
timestamp or an IMU spike is rejected until ``gate_reacquire_samples`` consecutive rejected samples
agree with each other. At start-up the first fix is used only once ``initial_fix_samples``
consecutive fixes agree. A rejected heading leaves the position usable with the dead-reckoned
heading (``ScreenResult.heading_measured`` False). Consistent headings must also agree with the
course over ground or, standing still, lie within ``heading_reacquire_max_rad`` of the
dead-reckoned heading plus its uncertainty, which grows with the commanded turning
(``heading_spread_rad``) and at least at ``heading_drift_radps``.

Each gate in full, with its fault names and their meanings: docs/controller-notes.md.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass
from typing import Any

import numpy as np

from trackmpc._validate import POSITIVE, POSITIVE_INT, Maybe, Real, Validated, param
from trackmpc.control.supervisor.fixes import Fix, FixHistory
from trackmpc.interfaces import Measurement
from trackmpc.model.kinematics import wrap_angle
from trackmpc.model.limits import InputLimits, enforce

__all__ = [
    "PLAUSIBLE_SPEED_FACTOR",
    "ScreenConfig",
    "ScreenResult",
    "MeasurementScreen",
    "finite",
    "rate_limit",
    "stop_command",
]


#: Encoder speeds above this multiple of the tracks' speed limit are implausible (the drives
#: cannot exceed their limit by that much; a glitching encoder can).
PLAUSIBLE_SPEED_FACTOR = 5.0


@dataclass(frozen=True, kw_only=True)
class ScreenConfig(Validated):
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
    max_track_speed_mps : float or None
        Encoder speeds above this are implausible; None: :data:`PLAUSIBLE_SPEED_FACTOR` times
        the track speed limit the screen is given (3 m/s at Table 2's 0.6 m/s), so that a
        faster vehicle's encoders are not rejected.
    timestamp_jump_factor : float
        A timestamp more than this many periods after the previous one is a jump.
    encoder_freeze_samples : int
        Encoder speeds that repeat bit for bit over this many samples while the commands moved by
        more than ``encoder_freeze_command_mps`` are a frozen encoder.
    encoder_freeze_command_mps : float
        See ``encoder_freeze_samples``.
    heading_reacquire_max_rad : float
        Consistent gated headings are re-accepted only within this of the dead-reckoned heading
        (module docstring).
    max_position_m : float
        |x| or |y| above this (m) is implausible (large enough for UTM coordinates).
    initial_fix_samples : int
        Consecutive consistent fixes needed before the first one is used (module docstring).
    heading_drift_radps : float
        Least growth rate of the dead-reckoned heading's uncertainty (rad/s): after at most
        ``(pi - heading_reacquire_max_rad) / heading_drift_radps`` (16 s) without a measured
        heading, consistent fixes are adopted whatever the dead-reckoned heading.
    course_min_distance_m : float
        Displacement over the last ``gate_reacquire_samples`` fixes below which there is no
        course over ground (m).
    course_tolerance_rad : float
        A heading further than this from the course over ground disagrees with the motion.
    """

    position_gate_m: float = param(0.3, POSITIVE)
    heading_gate_rad: float = param(0.5, POSITIVE)
    gate_reacquire_samples: int = param(5, POSITIVE_INT)
    max_attitude_rad: float = param(math.radians(35.0), POSITIVE)
    max_attitude_jump_rad: float = param(math.radians(8.0), POSITIVE)
    max_track_speed_mps: float | None = param(
        None, Maybe(POSITIVE, f"{PLAUSIBLE_SPEED_FACTOR:g} x the track speed limit")
    )
    timestamp_jump_factor: float = param(3.0, POSITIVE)
    encoder_freeze_samples: int = param(5, POSITIVE_INT)
    encoder_freeze_command_mps: float = param(0.03, POSITIVE)
    heading_reacquire_max_rad: float = param(0.5 * math.pi, POSITIVE)
    max_position_m: float = param(2.0e7, POSITIVE)
    initial_fix_samples: int = param(3, POSITIVE_INT)
    heading_drift_radps: float = param(0.1, POSITIVE)
    course_min_distance_m: float = param(0.1, POSITIVE)
    course_tolerance_rad: float = param(1.0, Real(0.0, math.pi, low_open=True))


@dataclass(frozen=True)
class ScreenResult:
    """What of one measurement may be used.

    Attributes
    ----------
    pose : ndarray, shape (3,) or None
        The measured pose if usable (heading wrapped), else None.  When only the heading was
        rejected, the measured position with the dead-reckoned heading (see
        ``heading_measured``).
    attitude : ndarray, shape (2,) or None
        ``[pitch, roll]`` if usable.
    track_speeds : ndarray, shape (2,) or None
        Encoder speeds if usable.
    fresh : bool
        The timestamp advanced, so the sample is new information.
    faults : tuple of str
        Names of what was rejected and why.
    heading_measured : bool
        False when ``pose`` carries the dead-reckoned heading (the measured one was rejected).
    """

    pose: np.ndarray | None
    attitude: np.ndarray | None
    track_speeds: np.ndarray | None
    fresh: bool
    faults: tuple[str, ...]
    heading_measured: bool = True

    @property
    def full_fix(self) -> bool:
        """A measured position and heading."""
        return self.pose is not None and self.heading_measured


def finite(*values: Any) -> bool:
    """All values convert to finite floats (False for anything that does not convert)."""
    try:
        for v in values:  # a loop, not all(generator): called ~10 times per control step
            if not math.isfinite(float(v)):
                return False
    except (TypeError, ValueError):
        return False
    return True


class MeasurementScreen:
    """Field-by-field screening of measurements (stateful: last timestamp, gate counters)."""

    def __init__(
        self,
        config: ScreenConfig | None = None,
        period_s: float = 0.1,
        track_speed_limit_mps: float = InputLimits().max_speed_mps,
    ) -> None:
        self.config = config if config is not None else ScreenConfig()
        self.period_s = period_s
        given = self.config.max_track_speed_mps
        #: Encoder speeds above this are implausible (m/s; ScreenConfig.max_track_speed_mps).
        self.max_track_speed_mps = (
            float(given) if given is not None else PLAUSIBLE_SPEED_FACTOR * track_speed_limit_mps
        )
        n = self.config.gate_reacquire_samples
        self._last_t: float | None = None
        self._stale_t: deque[float] = deque(maxlen=n)
        self._last_attitude: np.ndarray | None = None
        self._gated_attitude: deque[np.ndarray] = deque(maxlen=n)
        self._gated: deque[np.ndarray] = deque(maxlen=n)
        self._encoder_history: deque[tuple[tuple[float, float], tuple[float, float]]] = deque(
            maxlen=self.config.encoder_freeze_samples
        )
        cfg = self.config
        self._fixes = FixHistory(
            max(n, cfg.initial_fix_samples),
            cfg.position_gate_m,
            cfg.heading_gate_rad,
            cfg.course_min_distance_m,
            cfg.course_tolerance_rad,
        )
        self._heading_uncertainty = 0.0  # of the dead-reckoned heading (rad)

    def reset(self) -> None:
        """Forget all history (the next fixes are gated by each other only)."""
        self._last_t = None
        self._stale_t.clear()
        self._last_attitude = None
        self._gated_attitude.clear()
        self._gated.clear()
        self._encoder_history.clear()
        self._fixes.clear()
        self._heading_uncertainty = 0.0

    def screen(
        self,
        m: Measurement,
        predicted_pose: np.ndarray | None,
        last_command: np.ndarray | None = None,
        heading_spread_rad: float = 0.0,
    ) -> ScreenResult:
        """Screen ``m`` against the dead-reckoned ``predicted_pose`` (None: no gate).

        ``last_command`` (the command applied since the previous sample) lets the screen tell a
        frozen encoder from a steady speed and forwards from backwards; ``heading_spread_rad``
        is how much the heading change of the prediction step may be off (module docstring).
        """
        faults: list[str] = []
        previous_t = self._last_t
        fresh = self._check_time(m, faults)
        dt = float(m.t_s) - previous_t if fresh and previous_t is not None else self.period_s
        if not 0.0 < dt <= self.config.timestamp_jump_factor * self.period_s:
            dt = self.period_s
        self._heading_uncertainty += abs(heading_spread_rad) + self.config.heading_drift_radps * dt
        encoder_faults: list[str] = []
        speeds = self._check_encoders(m, last_command, encoder_faults)
        pose, heading_measured = (
            self._check_pose(m, predicted_pose, faults, _mean_speed(speeds, last_command))
            if fresh
            else (None, False)
        )
        if pose is not None and heading_measured:
            self._heading_uncertainty = 0.0
        attitude = self._check_attitude(m, faults)
        faults += encoder_faults
        return ScreenResult(
            pose=pose,
            attitude=attitude,
            track_speeds=speeds,
            fresh=fresh,
            faults=tuple(faults),
            heading_measured=heading_measured,
        )

    def _check_encoders(
        self, m: Measurement, last_command: np.ndarray | None, faults: list[str]
    ) -> np.ndarray | None:
        if not finite(m.v_sl_mps, m.v_sr_mps):
            faults.append("encoder_nonfinite")
            return None
        v_sl, v_sr = float(m.v_sl_mps), float(m.v_sr_mps)
        if max(abs(v_sl), abs(v_sr)) > self.max_track_speed_mps:
            faults.append("encoder_implausible")
            return None
        speeds = np.array([v_sl, v_sr])
        if last_command is None:
            return speeds
        history = self._encoder_history
        # plain floats: this runs every step, NumPy's per-call overhead would dominate
        history.append(((v_sl, v_sr), (float(last_command[0]), float(last_command[1]))))
        if len(history) == history.maxlen and all(h[0] == (v_sl, v_sr) for h in history):
            moved = (
                max(max(h[1][i] for h in history) - min(h[1][i] for h in history) for i in (0, 1))
                > self.config.encoder_freeze_command_mps
            )
            if moved:
                faults.append("encoder_frozen")
                return None
        return speeds

    def _check_time(self, m: Measurement, faults: list[str]) -> bool:
        if not finite(m.t_s):
            faults.append("timestamp_nonfinite")
            return False
        t = float(m.t_s)
        max_step = self.config.timestamp_jump_factor * self.period_s
        if self._last_t is None or t > self._last_t:
            if self._last_t is not None and t - self._last_t > max_step:
                faults.append("timestamp_jump")
            self._last_t = t
            self._stale_t.clear()
            return True
        faults.append("timestamp_repeated" if t == self._last_t else "timestamp_out_of_order")
        # Stale stamps that advance among themselves like a clock: the time base moved back.
        stale = self._stale_t
        if stale and not 0.0 < t - stale[-1] <= max_step:
            stale.clear()
        stale.append(t)
        if len(stale) >= self.config.gate_reacquire_samples:
            faults.append("timestamp_resynced")
            self._last_t = t
            stale.clear()
            return True
        return False

    def _check_pose(
        self, m: Measurement, predicted: np.ndarray | None, faults: list[str], speed: float
    ) -> tuple[np.ndarray | None, bool]:
        """The usable pose and whether its heading is the measured one (module docstring)."""
        cfg = self.config
        if not finite(m.x_m, m.y_m):
            faults.append("gnss_position_nonfinite")
            return None, False
        if max(abs(float(m.x_m)), abs(float(m.y_m))) > cfg.max_position_m:
            faults.append("gnss_position_implausible")
            return None, False
        heading = float(wrap_angle(float(m.theta_rad))) if finite(m.theta_rad) else math.nan
        fix = Fix(
            float(m.t_s),
            float(m.x_m),
            float(m.y_m),
            heading,
            speed,
            float(m.position_sigma_m) if finite(m.position_sigma_m) else math.nan,
        )
        if predicted is None:  # start-up: the first fixes gate each other
            self._gated.clear()
            self._fixes.add(fix)
            if not math.isfinite(heading):
                faults.append("gnss_heading_nonfinite")
                return None, False
            if not self._fixes.consistent(cfg.initial_fix_samples):
                faults.append("gnss_initialising")
                return None, False
            return np.array([fix.x_m, fix.y_m, heading], dtype=float), True
        jump = math.hypot(fix.x_m - predicted[0], fix.y_m - predicted[1])
        position_ok = jump <= cfg.position_gate_m
        if not math.isfinite(heading):  # the position alone, with the dead-reckoned heading
            faults.append("gnss_heading_nonfinite")
            self._fixes.add(fix)
            return self._partial(fix, predicted, faults), False
        if position_ok:
            self._fixes.add(fix)
        course = self._fixes.course()
        pose = np.array([fix.x_m, fix.y_m, heading], dtype=float)
        turn = abs(float(wrap_angle(heading - float(predicted[2]))))
        mismatch = course is not None and not self._fixes.agrees_with_course(heading, course)
        heading_ok = turn <= cfg.heading_gate_rad and not mismatch
        if position_ok and heading_ok:
            self._gated.clear()
            return pose, True
        if not position_ok:
            faults.append("gnss_position_outlier")
        if not heading_ok:
            faults.append("gnss_heading_outlier")
        if mismatch:
            faults.append("gnss_heading_course_mismatch")
        consistent = self._consistent_after_gate(pose)
        if consistent:
            self._gated.clear()
        position_usable = position_ok or consistent
        # standing still: as far as the dead-reckoned heading can have drifted; moving: the
        # course over ground confirmed the measured heading (it did not disagree)
        reachable = turn <= cfg.heading_reacquire_max_rad + self._heading_uncertainty
        heading_usable = heading_ok or (
            consistent and not mismatch and (reachable or course is not None)
        )
        if (position_usable and not position_ok) or (heading_usable and not heading_ok):
            faults.append("gnss_reacquired")
        if heading_usable and turn > cfg.heading_reacquire_max_rad:
            faults.append("gnss_reinitialised")
        if position_usable and not position_ok:
            self._fixes.add(fix)
        if position_usable and heading_usable:
            return pose, True
        if position_usable:
            return self._partial(fix, predicted, faults), False
        return None, False

    def _partial(self, fix: Fix, predicted: np.ndarray, faults: list[str]) -> np.ndarray:
        """The measured position with the dead-reckoned heading -- or with the course over
        ground when the vehicle moves and the dead-reckoned heading disagrees with it."""
        heading = float(wrap_angle(float(predicted[2])))
        course = self._fixes.course()
        if course is not None and not self._fixes.agrees_with_course(heading, course):
            heading = course
            faults.append("heading_from_course")
        return np.array([fix.x_m, fix.y_m, heading], dtype=float)

    def _consistent_after_gate(self, pose: np.ndarray) -> bool:
        """True once the gated samples have agreed with each other for long enough."""
        if self._gated:
            last = self._gated[-1]
            step = math.hypot(pose[0] - last[0], pose[1] - last[1])
            if (
                step > self.config.position_gate_m
                or abs(wrap_angle(pose[2] - last[2])) > self.config.heading_gate_rad
            ):
                self._gated.clear()
        self._gated.append(pose)
        return len(self._gated) >= self.config.gate_reacquire_samples

    def _check_attitude(self, m: Measurement, faults: list[str]) -> np.ndarray | None:
        if not finite(m.pitch_rad, m.roll_rad):
            faults.append("imu_nonfinite")
            return None
        pitch, roll = float(m.pitch_rad), float(m.roll_rad)
        att = np.array([pitch, roll])
        cfg = self.config
        if max(abs(pitch), abs(roll)) > cfg.max_attitude_rad:
            faults.append("imu_spike")
            return None
        last = self._last_attitude
        if (
            last is None
            or max(abs(pitch - float(last[0])), abs(roll - float(last[1])))
            <= cfg.max_attitude_jump_rad
        ):
            self._gated_attitude.clear()
            self._last_attitude = att
            return att
        faults.append("imu_spike")
        gated = self._gated_attitude
        if gated and np.max(np.abs(att - gated[-1])) > cfg.max_attitude_jump_rad:
            gated.clear()
        gated.append(att)
        if len(gated) >= cfg.gate_reacquire_samples:  # it really is tilted that much
            faults.append("imu_reacquired")
            gated.clear()
            self._last_attitude = att
            return att
        return None


def _mean_speed(speeds: np.ndarray | None, last_command: np.ndarray | None) -> float:
    """Mean track speed (m/s) from the encoders, else the last command, else NaN."""
    for value in (speeds, last_command):
        if value is None:
            continue
        if type(value) is np.ndarray and value.shape == (2,) and value.dtype == np.float64:
            a, b = float(value[0]), float(value[1])
            if math.isfinite(a) and math.isfinite(b):
                return (0.0 + a + b) / 2.0  # np.mean's sum order (and its +0.0 for -0, -0)
        elif finite(*np.ravel(value)):
            return float(np.mean(value))
    return math.nan


def rate_limit(u: np.ndarray, last: np.ndarray, limits: InputLimits) -> np.ndarray:
    """Clip ``u`` to the amplitude limits and to one increment from ``last`` (NaN -> last):
    :func:`trackmpc.model.limits.enforce`, the one shaping rule."""
    return enforce(u, last, limits)


def stop_command(last: np.ndarray, limits: InputLimits) -> np.ndarray:
    """One step of a controlled stop: towards zero by at most one increment per track."""
    return rate_limit(np.zeros(2), last, limits)
