"""The Stanley steering law adapted to a skid-steered vehicle, with an along-track speed loop.

G. M. Hoffmann, C. J. Tomlin, M. Montemerlo, S. Thrun, "Autonomous Automobile Trajectory
Tracking for Off-Road Driving: Controller Design, Experimental Validation and Racing", ACC 2007;
S. Thrun et al., "Stanley: The Robot that Won the DARPA Grand Challenge", J. Field Robotics
23(9), 2006.  Stanley steers the front wheels by ``delta = e_theta + atan(k e / v)``; a tracked
vehicle has no steering angle, so the same error signal becomes a yaw-rate command around the
curvature feed-forward::

    omega = v kappa_c + k_heading (e_theta + atan(k_cross e_y / (v + v_soft)))

with the errors against the path point closest to the vehicle centre (arc length ``s_c``):
``e_theta = wrap(theta_path(s_c) - theta)``, ``e_y`` the signed distance of the path from the
vehicle (> 0 when the path is to the left), ``kappa_c`` the path curvature at ``s_c`` and
``v_soft`` the softening speed of Hoffmann et al. that keeps the law finite at low speed.

Linearised on a straight path (``psi = -e_theta``, ``d = -e_y``), ``d' = v psi`` and
``psi' = -k_heading psi - k_heading k_cross d / (v + v_soft)``: a second-order system with
natural frequency ``sqrt(k_heading k_cross v / (v + v_soft))``.

Speed: the along-track loop of :mod:`trackmpc.control.baselines.common` against the time-indexed
reference point.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from trackmpc._validate import NON_NEGATIVE, POSITIVE, Text, param
from trackmpc.control.baselines.common import (
    BaselineConfig,
    BaselineController,
    BodyCommandLaw,
    scheduled_speed,
)
from trackmpc.control.law import Situation
from trackmpc.model.kinematics import wrap_angle
from trackmpc.reference import ReferenceSample

__all__ = ["StanleyConfig", "StanleyController", "StanleyLaw"]


@dataclass(frozen=True, kw_only=True)
class StanleyConfig(BaselineConfig):
    """Stanley's law as a yaw-rate command (Hoffmann et al. 2007; module docstring).

    Default gains: the grid search of :mod:`trackmpc.control.baselines` (its docstring).
    Grid (92 combinations): ``k_heading_per_s in {1, 2, 3}`` x ``k_cross_per_s in {0.5, 1, 2,
    4}`` x ``softening_speed_mps in {0.05, 0.2}`` x ``k_along_per_s in {0.6, 1.0, 1.5}``;
    round 2 ``k_heading_per_s in {3, 4, 5}`` x ``k_along_per_s in {1.5, 2, 3}`` (k_cross 1,
    both v_soft); round 3 ``k_along_per_s in {4, 6}`` (k_heading 4 and 5, v_soft 0.2).
    Chosen (score 2.38; lateral 0.58 cm, longitudinal 0.90 cm, heading 0.009 rad):
    ``k_heading_per_s = 4``, ``k_cross_per_s = 1``, ``softening_speed_mps = 0.2``,
    ``k_along_per_s = 4``.

    Parameters
    ----------
    k_heading_per_s : float
        Gain from the steering error to the yaw rate (1/s).
    k_cross_per_s : float
        Stanley's cross-track gain k (1/s): ``atan(k e_y / v)``.
    softening_speed_mps : float
        v_soft (m/s), > 0.
    k_along_per_s : float
        Gain of the along-track speed loop (1/s).
    """

    name: str = param("stanley", Text())
    k_heading_per_s: float = param(4.0, POSITIVE)
    k_cross_per_s: float = param(1.0, NON_NEGATIVE)
    softening_speed_mps: float = param(0.2, POSITIVE)
    k_along_per_s: float = param(4.0, NON_NEGATIVE)


class StanleyLaw(BodyCommandLaw):
    """The Stanley law (module docstring)."""

    def body_command(self, situation: Situation, ref: ReferenceSample) -> tuple[float, float]:
        cfg = self.config
        pose = situation.pose
        v = scheduled_speed(pose, ref, cfg.k_along_per_s, self.limits.max_speed_mps)
        s_c, cross, _ = self.reference.project(
            float(pose[0]), float(pose[1]), float(ref.s_m), cfg.resync_window_m
        )
        closest = self.reference.sample_at_s(float(s_c))
        e_theta = float(wrap_angle(float(closest.theta_rad) - pose[2]))
        e_y = -float(cross)  # cross > 0: the vehicle is left of the path
        steer = e_theta + math.atan(cfg.k_cross_per_s * e_y / (v + cfg.softening_speed_mps))
        return v, v * float(closest.curvature_per_m) + cfg.k_heading_per_s * steer


class StanleyController(BaselineController):
    """Stanley (Hoffmann et al. 2007) as a yaw-rate command with curvature feed-forward and an
    along-track speed loop."""

    config_class = StanleyConfig
    law_class = StanleyLaw
