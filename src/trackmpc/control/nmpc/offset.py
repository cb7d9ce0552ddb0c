"""Offset-free tracking: an integral of the cross-track error that shifts the path laterally.

Beyond the paper. The NMPC of Eq. 11 has no integral action, so a lateral disturbance that the
kinematic model does not contain leaves a steady cross-track offset: gravity pulling the vehicle
down a cross-slope (Eq. 5's x_c only describes the slip of a turn), tracks settling into ruts
beside the path, a left/right drive mismatch. As in offset-free MPC, a disturbance state is
estimated from the tracking error: the lateral offset ``s`` (m, left positive) by which the
reference poses of the OCP are moved along the path's left normal
``n = (-sin theta_ref, cos theta_ref)``::

    s_{k+1} = clip(s_k - k_i * Ts * e_y,k,  -s_max, s_max)

with ``e_y`` the signed cross-track error of the measured pose (m, left positive), so a steady
``e_y < 0`` moves the target left. It integrates only RTK-fixed fixes while ``|e_y|`` is below
``integrate_below_m``, holds its value otherwise and is cleared by :meth:`reset`. The time
constant is ``1 / k_i`` (s); ``k_i = 0`` switches it off (the paper).

Frame (:class:`OffsetFrame`). ``path`` (the default): ``s`` is a scalar along the path's left
normal, so it keeps its sign relative to the driving direction -- right for a vehicle-fixed bias
(a drive mismatch), wrong after a U-turn for a world-fixed one (a cross-slope). ``world``: the
integral is a world-frame vector ``o`` with ``o_{k+1} = o_k - k_i Ts e_y n_k`` (clipped to
``|o| <= s_max``) and the applied shift is ``s = o . n``, which flips with the driving direction.

Why the integral is gated, and what it was measured to remove: docs/controller-notes.md.
"""

from __future__ import annotations

import math
from enum import Enum

import numpy as np

__all__ = ["LateralOffsetIntegrator", "OffsetFrame", "shift_laterally"]


class OffsetFrame(str, Enum):
    """In which frame the offset integral is kept (module docstring)."""

    PATH = "path"  # a scalar along the path's left normal
    WORLD = "world"  # a world-frame vector, projected on the current normal


class LateralOffsetIntegrator:
    """The integral of the cross-track error (module docstring).

    Parameters
    ----------
    gain_per_s : float
        k_i (1/s), >= 0.
    limit_m : float
        s_max (m), > 0.
    integrate_below_m : float
        Largest |e_y| (m) that is integrated.
    frame : OffsetFrame
        ``path`` (a scalar) or ``world`` (a vector; module docstring).
    """

    def __init__(
        self,
        gain_per_s: float,
        limit_m: float,
        integrate_below_m: float,
        frame: OffsetFrame = OffsetFrame.PATH,
    ) -> None:
        self.gain_per_s = float(gain_per_s)
        self.limit_m = float(limit_m)
        self.integrate_below_m = float(integrate_below_m)
        self.frame = OffsetFrame(frame)
        self.offset_m = 0.0
        self._vector = (0.0, 0.0)  # the world-frame integral (frame ``world``)

    def reset(self) -> None:
        """Forget the offset."""
        self.offset_m = 0.0
        self._vector = (0.0, 0.0)

    def update(
        self, cross_track_m: float, rtk_fixed: bool, dt_s: float, path_heading_rad: float = 0.0
    ) -> float:
        """Account one step; returns the offset to apply (m, left positive) at a path point of
        heading ``path_heading_rad`` (used by the ``world`` frame)."""
        integrate = (
            self.gain_per_s > 0.0
            and rtk_fixed
            and math.isfinite(cross_track_m)
            and abs(cross_track_m) < self.integrate_below_m
            and math.isfinite(dt_s)
        )
        if self.frame is OffsetFrame.PATH:
            if integrate:
                s = self.offset_m - self.gain_per_s * dt_s * cross_track_m
                self.offset_m = min(max(s, -self.limit_m), self.limit_m)
            return self.offset_m
        if not math.isfinite(path_heading_rad):
            return self.offset_m
        n_x, n_y = -math.sin(path_heading_rad), math.cos(path_heading_rad)
        o_x, o_y = self._vector
        if integrate:
            step = self.gain_per_s * dt_s * cross_track_m
            o_x, o_y = o_x - step * n_x, o_y - step * n_y
            norm = math.hypot(o_x, o_y)
            if norm > self.limit_m:
                o_x, o_y = o_x * self.limit_m / norm, o_y * self.limit_m / norm
            self._vector = (o_x, o_y)
        self.offset_m = o_x * n_x + o_y * n_y
        return self.offset_m


def shift_laterally(
    x_m: np.ndarray, y_m: np.ndarray, theta_rad: np.ndarray, offset_m: float
) -> tuple[np.ndarray, np.ndarray]:
    """Path points moved by ``offset_m`` along their left normal (m; arrays of one shape)."""
    if offset_m == 0.0:
        return x_m, y_m
    return x_m - offset_m * np.sin(theta_rad), y_m + offset_m * np.cos(theta_rad)
