"""Pure pursuit (Coulter 1992) with an along-track speed loop, for a skid-steered vehicle.

R. C. Coulter, "Implementation of the Pure Pursuit Path Tracking Algorithm", CMU-RI-TR-92-01,
1992.  The goal point ``g`` is where a circle of radius ``L_d`` (the lookahead distance) about
the vehicle first crosses the path ahead of the closest path point; the arc through the vehicle,
tangent to its heading and through ``g``, has the curvature::

    kappa = 2 sin(alpha) / L_d        alpha = angle of g in the vehicle frame

(``|g - p|`` replaces ``L_d`` when the vehicle is further than ``L_d`` from the path and ``g`` is
the path point ``L_d`` ahead of the closest one).  The yaw rate is ``omega = v kappa``.  Beyond
the end of the path it continues straight along the final heading (the supervisor stops the
vehicle at the end).

Lookahead: fixed (``L_d = lookahead_m``) or speed-proportional
(``L_d = max(lookahead_m, lookahead_time_s |v|)``, the usual adaptive form).

Speed: the along-track loop of :mod:`trackmpc.control.baselines.common`,
``v = clip(v_r + k_along e_along, 0, v_max)`` against the time-indexed reference point.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import Enum
from typing import Any

import numpy as np

from trackmpc._validate import NON_NEGATIVE, POSITIVE, Choice, Text, param
from trackmpc.control.baselines.common import (
    BaselineConfig,
    BaselineController,
    BodyCommandLaw,
    scheduled_speed,
)
from trackmpc.control.law import Situation
from trackmpc.reference import Reference, ReferenceSample

__all__ = ["Lookahead", "PurePursuitConfig", "PurePursuitController", "PurePursuitLaw"]


class Lookahead(str, Enum):
    """How the lookahead distance is chosen."""

    FIXED = "fixed"  # L_d = lookahead_m
    SPEED = "speed"  # L_d = max(lookahead_m, lookahead_time_s |v|)


@dataclass(frozen=True, kw_only=True)
class PurePursuitConfig(BaselineConfig):
    """Pure pursuit with an along-track speed loop (Coulter 1992; module docstring).

    Default gains: the grid search of :mod:`trackmpc.control.baselines` (its docstring).
    Grid (55 combinations): fixed lookahead ``lookahead_m in {0.2, 0.3, 0.5, 0.8}`` x
    ``k_along_per_s in {0.3, 0.6, 1.0, 1.5}``, speed-proportional ``lookahead_m in {0.2, 0.3,
    0.5}`` x ``lookahead_time_s in {0.5, 1.0, 1.5}`` x ``k_along_per_s in {0.6, 1.0, 1.5}``;
    rounds 2-3 ``k_along_per_s in {2, 3, 4, 6}`` for the best of each mode.  Chosen (score
    2.66; lateral 0.70 cm, longitudinal 0.96 cm, heading 0.010 rad): speed-proportional,
    ``lookahead_m = 0.2``, ``lookahead_time_s = 1.0``, ``k_along_per_s = 3.0`` (4.0: 2.66,
    the fixed 0.5 m lookahead: 2.73).

    Parameters
    ----------
    lookahead : Lookahead
        Fixed or speed-proportional lookahead.
    lookahead_m : float
        The lookahead distance L_d (fixed), or its minimum (speed-proportional) (m).
    lookahead_time_s : float
        L_d per unit speed in the speed-proportional mode (s).
    k_along_per_s : float
        Gain of the along-track speed loop (1/s).
    """

    name: str = param("pure-pursuit", Text())
    lookahead: Lookahead = param(Lookahead.SPEED, Choice(Lookahead))
    lookahead_m: float = param(0.2, POSITIVE)
    lookahead_time_s: float = param(1.0, POSITIVE)
    k_along_per_s: float = param(3.0, NON_NEGATIVE)


class PurePursuitLaw(BodyCommandLaw):
    """The pure-pursuit law (module docstring)."""

    def __init__(self, *args: Any) -> None:
        super().__init__(*args)
        self.set_reference(self.reference)

    def set_reference(self, reference: Reference) -> None:
        """Track ``reference`` from the next step on (its points for the goal search)."""
        super().set_reference(reference)
        self._points = np.ascontiguousarray(reference.points)
        self._s = np.ascontiguousarray(reference.s_m)
        self._end_heading = float(reference.theta_rad[-1])

    def lookahead_distance(self, v: float) -> float:
        """L_d (m) at body speed ``v``."""
        cfg = self.config
        if cfg.lookahead is Lookahead.SPEED:
            return max(cfg.lookahead_m, cfg.lookahead_time_s * abs(v))
        return cfg.lookahead_m

    def _point_at(self, s_m: float) -> np.ndarray:
        """The path point at arc length ``s_m`` (m), extended straight beyond the end."""
        s, pts = self._s, self._points
        beyond = s_m - float(s[-1])
        if beyond > 0.0:
            return pts[-1] + beyond * np.array(
                [math.cos(self._end_heading), math.sin(self._end_heading)]
            )
        return np.array([np.interp(s_m, s, pts[:, 0]), np.interp(s_m, s, pts[:, 1])])

    def _path_ahead(self, s0: float, length: float) -> np.ndarray:
        """Path points from arc length ``s0`` to ``s0 + length`` (m), shape (n, 2), extended
        straight along the final heading beyond the end of the path."""
        s = self._s
        i0 = max(int(np.searchsorted(s, s0, side="right")) - 1, 0)
        i1 = int(np.searchsorted(s, s0 + length, side="right")) + 1
        pts = self._points[i0:i1]
        beyond = s0 + length - float(s[-1])
        if beyond > 0.0:
            tail = np.array([math.cos(self._end_heading), math.sin(self._end_heading)])
            extra = self._points[-1] + np.outer(np.linspace(0.05, beyond + 0.05, 8), tail)
            pts = np.vstack([pts, extra])
        return pts

    def goal_point(self, pose: np.ndarray, s_closest: float, lookahead: float) -> np.ndarray:
        """The goal point (module docstring): where the circle of radius ``lookahead`` about
        the vehicle first leaves through the path ahead of ``s_closest``, shape (2,)."""
        pts = self._path_ahead(s_closest, 3.0 * lookahead + 0.2)
        q = pose[:2]
        d = np.hypot(pts[:, 0] - q[0], pts[:, 1] - q[1])
        outside = np.nonzero(d >= lookahead)[0]
        if outside.size == 0:
            return pts[-1]
        j = int(outside[0])
        if j == 0:  # the vehicle is further than L_d from the path: the point L_d ahead
            return self._point_at(s_closest + lookahead)
        # the circle |a + t (b - a) - q| = L_d on the segment a -> b that crosses it
        a, b = pts[j - 1], pts[j]
        ab, aq = b - a, a - q
        qa, qb, qc = ab @ ab, 2.0 * (ab @ aq), aq @ aq - lookahead * lookahead
        t = (-qb + math.sqrt(max(qb * qb - 4.0 * qa * qc, 0.0))) / (2.0 * qa)
        return a + min(max(t, 0.0), 1.0) * ab

    def curvature(self, pose: np.ndarray, goal: np.ndarray) -> float:
        """``2 sin(alpha) / |g - p|`` of the arc through the goal point (1/m)."""
        dx, dy = goal[0] - pose[0], goal[1] - pose[1]
        dist = math.hypot(dx, dy)
        if dist < 1e-9:
            return 0.0
        lateral = -math.sin(pose[2]) * dx + math.cos(pose[2]) * dy
        return 2.0 * lateral / (dist * dist)

    def body_command(self, situation: Situation, ref: ReferenceSample) -> tuple[float, float]:
        pose = situation.pose
        v = scheduled_speed(pose, ref, self.config.k_along_per_s, self.limits.max_speed_mps)
        s_closest = self.reference.project(
            float(pose[0]), float(pose[1]), float(ref.s_m), self.config.resync_window_m
        )[0]
        goal = self.goal_point(pose, float(s_closest), self.lookahead_distance(v))
        return v, v * self.curvature(pose, goal)


class PurePursuitController(BaselineController):
    """Pure pursuit (Coulter 1992) with an along-track speed loop (fixed or speed-proportional
    lookahead)."""

    config_class = PurePursuitConfig
    law_class = PurePursuitLaw
