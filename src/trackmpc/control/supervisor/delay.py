"""Delay compensation: the pose a command acts on, predicted from the pose a fix describes.

A GNSS fix describes the vehicle at its epoch ``t_e``, an age ``a = t_s - t_e`` before the
step; the command computed now reaches the ground ``d`` (the drives' transport delay) later.
The law should plan from the pose at ``t_s + d``.  Two ways to get there
(:class:`DelaySource`):

* ``assumed`` -- one known delay ``D = delay_compensation_s`` holds the age and ``d``
  together, and the command in force is held over it (as Autoware's MPC compensates its input
  delay);
* ``measured`` -- the age is each fix's own, ``t_s - Measurement.gnss_time_s`` (the receiver's
  epoch time, NMEA/UBX time of fix, a NavSatFix stamp), and ``delay_compensation_s`` is ``d``
  alone.  The fix is advanced over ``[t_e, t_s + d]`` with the commands that were in force
  then, a Smith predictor: command ``u_i``, issued at step time ``t_i``, acts on
  ``[t_i + d, t_{i+1} + d)``.  A fix without a usable epoch time (NaN, in the future, older than
  ``MAX_FIX_AGE_S``) keeps the last measured age; until one is measured, the configuration's
  ``assumed_fix_age_s`` stands in.

The motion over each piece is the slip-corrected model of
:mod:`trackmpc.control.supervisor.dead_reckoning`.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Callable
from dataclasses import replace
from enum import Enum

import numpy as np

from trackmpc.estimation.lm import SlipSample
from trackmpc.interfaces import Measurement

__all__ = ["MAX_FIX_AGE_S", "CommandHistory", "DelaySource", "SpeedHistory", "fix_age_s"]

#: Oldest fix age accepted from a timestamp (s); an older one is taken for a clock error.
MAX_FIX_AGE_S = 1.0


class DelaySource(str, Enum):
    """Where the age of the pose comes from (module docstring)."""

    ASSUMED = "assumed"
    MEASURED = "measured"


def fix_age_s(m: Measurement) -> float | None:
    """The age of ``m``'s fix, ``t_s - gnss_time_s`` (s), or None when it is not usable
    (non-finite, negative or above :data:`MAX_FIX_AGE_S`)."""
    try:
        age = float(m.t_s) - float(m.gnss_time_s)
    except (TypeError, ValueError):
        return None
    if not math.isfinite(age) or age < 0.0 or age > MAX_FIX_AGE_S:
        return None
    return age


class SpeedHistory:
    """The encoder track speeds of the last ``span_s`` seconds, read back at a fix's epoch.

    A reading at step time ``t`` is the mean speed over the encoder period before ``t``; the
    speeds that moved the vehicle up to an epoch ``t_e`` are the readings interpolated at
    ``t_e``, so the estimator sees a fix and the speeds of the same moment
    (``delay_source = measured``).
    """

    def __init__(self, span_s: float = MAX_FIX_AGE_S + 1.0) -> None:
        self._span_s = float(span_s)
        self._t: deque[float] = deque()
        self._v: deque[np.ndarray] = deque()

    def record(self, t_s: float, speeds: np.ndarray) -> None:
        """Remember the reading ``speeds`` (shape (2,), m/s) of step time ``t_s`` (s); a time
        not after the last one clears the history first."""
        if self._t and not t_s > self._t[-1]:
            self._t.clear()
            self._v.clear()
        self._t.append(float(t_s))
        self._v.append(np.asarray(speeds, dtype=float).reshape(2).copy())
        while self._t[0] < t_s - self._span_s:
            self._t.popleft()
            self._v.popleft()

    def at(self, t_s: float) -> np.ndarray | None:
        """The reading interpolated at ``t_s`` (held beyond the newest), shape (2,); None when
        ``t_s`` is before the oldest reading or nothing is recorded."""
        if not self._t or not t_s >= self._t[0]:
            return None
        t = np.fromiter(self._t, float, len(self._t))
        v = np.stack(self._v)
        return np.array([np.interp(t_s, t, v[:, 0]), np.interp(t_s, t, v[:, 1])])


class CommandHistory:
    """The commands of the last ``span_s`` seconds with the step times they were issued at.

    Parameters
    ----------
    span_s : float
        How far back commands are kept (s); older ones are dropped.
    """

    def __init__(self, span_s: float = MAX_FIX_AGE_S + 1.0) -> None:
        self._span_s = float(span_s)
        self._items: deque[tuple[float, np.ndarray]] = deque()

    def clear(self) -> None:
        """Forget every command (a reset, a new time base)."""
        self._items.clear()

    def record(self, t_s: float, u: np.ndarray) -> None:
        """Remember that ``u`` (shape (2,), m/s) was issued at step time ``t_s`` (s).

        A non-finite time or command, or a time not after the last one (a clock reset), clears
        the history first, so the pieces always run forward."""
        u = np.asarray(u, dtype=float).reshape(2).copy()
        if not math.isfinite(t_s) or not np.all(np.isfinite(u)):
            self._items.clear()
            return
        if self._items and t_s <= self._items[-1][0]:
            self._items.clear()
        self._items.append((float(t_s), u))
        while self._items and self._items[0][0] < t_s - self._span_s:
            self._items.popleft()

    def pieces(
        self, t_from_s: float, t_to_s: float, drive_delay_s: float, current: np.ndarray
    ) -> list[tuple[np.ndarray, float]]:
        """The commands acting on the ground over ``[t_from_s, t_to_s]``: ``(u, duration_s)``
        in time order, each command acting from ``drive_delay_s`` after its step time until the
        next one does; before the oldest known command acts, the oldest known; with no history,
        ``current`` (the command in force) throughout."""
        starts = [(t_i + drive_delay_s, u_i) for t_i, u_i in self._items]
        acting = starts[0][1] if starts else current
        for start, u_i in starts:
            if start > t_from_s:
                break
            acting = u_i
        pieces: list[tuple[np.ndarray, float]] = []
        t = t_from_s
        for start, u_i in starts:
            if start <= t:
                continue
            if start >= t_to_s:
                break
            pieces.append((acting, start - t))
            t, acting = start, u_i
        if t_to_s > t:
            pieces.append((acting, t_to_s - t))
        return pieces


def advance_fix(
    pose: np.ndarray,
    history: CommandHistory,
    t_now_s: float,
    age_s: float,
    drive_delay_s: float,
    current_u: np.ndarray,
    motion: Callable[[np.ndarray, np.ndarray, float], np.ndarray],
) -> np.ndarray:
    """The pose of a fix ``age_s`` old at step time ``t_now_s``, advanced to when this step's
    command acts (``t_now_s + drive_delay_s``) over the commands in force since (module
    docstring).

    Parameters
    ----------
    pose : ndarray, shape (3,)
        ``[x_m, y_m, theta_rad]`` at the fix's epoch.
    history : CommandHistory
        The commands issued, with their step times.
    t_now_s, age_s, drive_delay_s : float
        The step time, the fix's age and the drives' transport delay (s).
    current_u : ndarray, shape (2,)
        The command in force (m/s), used when the history is empty.
    motion : callable ``(pose, u, dt_s) -> pose``
        The motion over one piece (the slip-corrected dead reckoning).
    """
    for u, dt in history.pieces(t_now_s - age_s, t_now_s + drive_delay_s, drive_delay_s, current_u):
        pose = motion(pose, u, dt)
    return pose


def at_fix_epoch(
    sample: SlipSample, speeds: SpeedHistory, age_s: float | None
) -> SlipSample | None:
    """The estimator's sample at its fix's epoch: the epoch time and the encoder speeds of
    that moment (the pose and attitude are the fix's); None while those speeds are not known
    yet.  The sample's own speeds are recorded first; without a usable age (``None``) the
    sample is kept as it is."""
    speeds.record(sample.t_s, sample.track_speeds)
    if age_s is None:
        return sample
    at_epoch = speeds.at(sample.t_s - age_s)
    if at_epoch is None:
        return None
    return replace(sample, t_s=sample.t_s - age_s, track_speeds=at_epoch)
