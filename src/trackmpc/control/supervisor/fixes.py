"""Recent GNSS fixes of the measurement screen: do they agree with each other and with the motion?

The screen (:mod:`trackmpc.control.supervisor.screen`) gates each fix against the dead-reckoned
pose.  That gate needs a second opinion whenever the dead-reckoned pose itself may be wrong -- at
start-up (there is none yet), after a long outage, or after dead reckoning with a poor model -- and
that opinion comes from the fixes themselves:

* **Consistency**: consecutive fixes agree when the step between their positions is one the
  vehicle can drive -- at most ``(|v| + 0.2 m/s) dt`` plus 3 sigma of the receiver's noise (at
  least 3 cm), with ``v`` the mean track speed; ``position_tol_m`` when the speed is unknown --
  (the history restarts at a fix that does not) and, for :meth:`consistent`, their headings
  within ``heading_tol_rad`` (the vehicle turns a few degrees in one 100 ms period).
* **Course over ground**: when the vehicle has moved far enough over the kept fixes (at least
  ``course_min_distance_m`` and 8 times the receiver's reported 1-sigma, so that noise cannot
  fake a direction), the direction of the displacement, turned by pi when the tracks run
  backwards, is the direction the vehicle really drives in.  Only positions enter it, so a
  heading fault cannot hide itself.  A heading agrees with the course within
  ``course_tolerance_rad``: side-slip and the chord of a curve keep true headings within 25 deg
  of it on every built-in scenario (measured over 0.4 s windows of full runs), so the default
  1 rad never rejects a true heading, while a dual-antenna flip (pi) always disagrees.

Only the consistency of positions and headings and the direction of motion are used, so none of
this depends on the slip model whose failure it must survive.
"""

from __future__ import annotations

import itertools
import math
from collections import deque
from dataclasses import dataclass
from typing import cast

import numpy as np

from trackmpc.model.kinematics import wrap_angle

__all__ = ["Fix", "FixHistory"]

#: Speed the ground may exceed the tracks' mean speed by between two fixes (m/s): slip on a
#: slope, the actuator lag.
_SPEED_MARGIN_MPS = 0.2
#: Least allowance for position noise in a step between two fixes (m): 3 sigma of RTK.
_STEP_NOISE_M = 0.03


@dataclass(frozen=True)
class Fix:
    """One GNSS fix as the screen keeps it (SI units).

    Attributes
    ----------
    t_s : float
        Timestamp (s).
    x_m, y_m : float
        Position (m), finite.
    theta_rad : float
        Heading (rad), NaN when the receiver gave none.
    speed_mps : float
        Mean track speed over the period before the fix (m/s; encoders, else the command), NaN
        when unknown: its sign tells forwards from backwards.
    sigma_m : float
        The receiver's reported 1-sigma horizontal accuracy (m), NaN when not reported.
    """

    t_s: float
    x_m: float
    y_m: float
    theta_rad: float
    speed_mps: float
    sigma_m: float


class FixHistory:
    """The last ``samples`` fixes, restarted whenever a fix disagrees with the previous one.

    Parameters
    ----------
    samples : int
        Fixes kept (the n of the module docstring).
    position_tol_m, heading_tol_rad : float
        Largest change between consecutive consistent fixes.
    course_min_distance_m : float
        Displacement over the kept fixes below which there is no course.
    course_tolerance_rad : float
        Largest difference of a heading to the course that still agrees with it.
    """

    def __init__(
        self,
        samples: int,
        position_tol_m: float,
        heading_tol_rad: float,
        course_min_distance_m: float,
        course_tolerance_rad: float,
    ) -> None:
        self._fixes: deque[Fix] = deque(maxlen=max(2, samples))
        self._position_tol = position_tol_m
        self._heading_tol = heading_tol_rad
        self._course_min = course_min_distance_m
        self._course_tol = course_tolerance_rad

    def clear(self) -> None:
        """Forget every fix."""
        self._fixes.clear()

    def __len__(self) -> int:
        return len(self._fixes)

    def add(self, fix: Fix) -> None:
        """Append a fix; the history restarts with it when its position disagrees with the last
        one's."""
        if self._fixes and not self._drivable(self._fixes[-1], fix):
            self._fixes.clear()
        self._fixes.append(fix)

    def _drivable(self, a: Fix, b: Fix) -> bool:
        """The step from fix ``a`` to fix ``b`` is one the vehicle can drive (module
        docstring)."""
        step = math.hypot(b.x_m - a.x_m, b.y_m - a.y_m)
        dt = b.t_s - a.t_s
        if not (math.isfinite(b.speed_mps) and math.isfinite(dt) and dt > 0.0):
            return step <= self._position_tol
        sigma = max((s for s in (a.sigma_m, b.sigma_m) if math.isfinite(s)), default=0.0)
        return step <= (abs(b.speed_mps) + _SPEED_MARGIN_MPS) * dt + max(_STEP_NOISE_M, 3.0 * sigma)

    def consistent(self, n: int) -> bool:
        """The last ``n`` fixes agreed with each other in position and heading (all with a
        heading)."""
        fixes = list(self._fixes)[-n:]
        if len(fixes) < n or not all(math.isfinite(f.theta_rad) for f in fixes):
            return False
        return all(
            abs(float(wrap_angle(b.theta_rad - a.theta_rad))) <= self._heading_tol
            for a, b in itertools.pairwise(fixes)
        )

    def course(self) -> float | None:
        """Direction of motion over the kept fixes (rad), or None when the vehicle has not moved
        far enough (or the history is not full)."""
        fixes = self._fixes
        if len(fixes) < cast(int, fixes.maxlen):
            return None
        first, last = fixes[0], fixes[-1]
        dx, dy = last.x_m - first.x_m, last.y_m - first.y_m
        sigmas = [f.sigma_m for f in fixes if math.isfinite(f.sigma_m)]
        needed = max(self._course_min, 8.0 * max(sigmas, default=0.0))
        if math.hypot(dx, dy) < needed:
            return None
        speeds = [f.speed_mps for f in fixes if math.isfinite(f.speed_mps)]
        backwards = bool(speeds) and float(np.mean(speeds)) < 0.0
        return float(wrap_angle(math.atan2(dy, dx) + (math.pi if backwards else 0.0)))

    def agrees_with_course(self, theta_rad: float, course_rad: float) -> bool:
        """A heading agrees with the course (module docstring)."""
        return abs(float(wrap_angle(theta_rad - course_rad))) <= self._course_tol
