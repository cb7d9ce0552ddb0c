"""Kanayama's tracking law with feed-forward, against the time-indexed reference pose.

Y. Kanayama, Y. Kimura, F. Miyazaki, T. Noguchi, "A Stable Tracking Control Method for an
Autonomous Mobile Robot", IEEE ICRA 1990, pp. 384-389.  With the reference pose
``(x_r, y_r, theta_r)`` at the step's reference time, its speed ``v_r`` and yaw rate
``omega_r = v_r kappa_r``, and the errors in the vehicle frame
(:mod:`trackmpc.control.baselines.common`)::

    v     = v_r cos(e_theta) + k_x e_x
    omega = omega_r + v_r (k_y e_y + k_theta sin(e_theta))

Kanayama et al. prove the reference posture asymptotically stable for positive gains (a
Lyapunov function) and, linearising about zero error at constant ``v_r``, ``e_x' = -k_x e_x``
and ``e_y'' + v_r k_theta e_y' + v_r^2 k_y e_y = 0``: critically damped for
``k_theta = 2 sqrt(k_y)``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from trackmpc._validate import NON_NEGATIVE, POSITIVE, Text, param
from trackmpc.control.baselines.common import (
    BaselineConfig,
    BaselineController,
    BodyCommandLaw,
    vehicle_frame_errors,
)
from trackmpc.control.law import Situation
from trackmpc.reference import ReferenceSample

__all__ = ["KanayamaConfig", "KanayamaController", "KanayamaLaw"]


@dataclass(frozen=True, kw_only=True)
class KanayamaConfig(BaselineConfig):
    """Kanayama et al. (1990) tracking law with feed-forward (module docstring).

    Default gains: the grid search of :mod:`trackmpc.control.baselines` (its docstring).
    Grid (50 combinations): ``k_x_per_s in {0.5, 1, 2, 3}`` x ``k_y_per_m2 in {4, 10, 25}`` x
    ``k_theta_per_m in {2, 4, 8}``; round 2 ``k_x_per_s in {3, 4, 6}`` x ``k_y_per_m2 in
    {10, 25}`` x ``k_theta_per_m in {8, 12}``; round 3 ``k_y_per_m2 in {6, 10}`` x
    ``k_theta_per_m in {16, 24}`` (k_x 3).  Chosen (score 2.27; lateral 0.76 cm,
    longitudinal 0.97 cm, heading 0.006 rad): ``k_x_per_s = 3``, ``k_y_per_m2 = 10``,
    ``k_theta_per_m = 16`` -- overdamped (critical damping would be k_theta = 2 sqrt(k_y) =
    6.3): on noisy RTK fixes a heading-dominated correction is smoother.

    Parameters
    ----------
    k_x_per_s : float
        Along-track gain k_x (1/s).
    k_y_per_m2 : float
        Cross-track gain k_y (1/m^2).
    k_theta_per_m : float
        Heading gain k_theta (1/m).
    """

    name: str = param("kanayama", Text())
    k_x_per_s: float = param(3.0, NON_NEGATIVE)
    k_y_per_m2: float = param(10.0, POSITIVE)
    k_theta_per_m: float = param(16.0, POSITIVE)


class KanayamaLaw(BodyCommandLaw):
    """The Kanayama law (module docstring)."""

    def body_command(self, situation: Situation, ref: ReferenceSample) -> tuple[float, float]:
        cfg = self.config
        e_x, e_y, e_theta = vehicle_frame_errors(situation.pose, ref)
        v_r = float(ref.speed_mps)
        omega_r = v_r * float(ref.curvature_per_m)
        v = v_r * math.cos(e_theta) + cfg.k_x_per_s * e_x
        omega = omega_r + v_r * (cfg.k_y_per_m2 * e_y + cfg.k_theta_per_m * math.sin(e_theta))
        return v, omega


class KanayamaController(BaselineController):
    """Kanayama et al. (1990) tracking law with feed-forward against the time-indexed
    reference pose."""

    config_class = KanayamaConfig
    law_class = KanayamaLaw
