"""Tracking-loss supervision: is the vehicle still on its path?

A controller whose model, estimate or pose is wrong can drive away from the path while every
sensor and every solve looks healthy.  The supervisor therefore compares its pose estimate with
the path itself every step:

* cross-track error ``e_y``: the signed distance from the pose to the closest path point
  (:meth:`~trackmpc.reference.Reference.project`, searched within ``window_m`` of the tracked
  reference point, like the reference re-sync);
* heading error ``e_theta = wrap(theta - theta_path(s))`` at that point.

When ``|e_y| > cross_track_m`` or ``|e_theta| > heading_rad`` continuously for ``time_s``, tracking
is lost: the command carries the fault ``tracking_lost`` (and, where the step would have been
``OK``, the status :attr:`~trackmpc.interfaces.Status.TRACKING_LOST`), and the configured
:class:`TrackingLossReaction` applies:

* ``continue`` -- keep tracking (report only; the paper's behaviour);
* ``slow_down`` -- scale both track speeds by the same factor so that neither exceeds
  ``slow_speed_mps`` (the turning ratio, hence the driven curvature, is kept);
* ``stop`` -- a controlled stop within the increment limit.  The vehicle stays stopped while the
  errors stay out of bounds -- a real loss needs an operator (``reset()``) -- and resumes as soon
  as they are back, for example when consistent GNSS fixes re-initialise a wrong pose estimate.

Tracking is regained as soon as both errors are within their bounds again.
"""

from __future__ import annotations

import math
from enum import Enum

import numpy as np

from trackmpc.model.kinematics import wrap_angle
from trackmpc.reference import Reference

__all__ = ["TrackingLossMonitor", "TrackingLossReaction", "slow_down"]


class TrackingLossReaction(str, Enum):
    """What the supervisor does once tracking is lost (module docstring)."""

    CONTINUE = "continue"
    SLOW_DOWN = "slow_down"
    STOP = "stop"


def slow_down(u: np.ndarray, speed_mps: float) -> np.ndarray:
    """``u`` scaled so that ``max |u_i| <= speed_mps``, keeping the ratio of the track speeds."""
    top = float(np.max(np.abs(u)))
    return u * (speed_mps / top) if top > speed_mps else u


class TrackingLossMonitor:
    """Time spent beyond the error bounds (module docstring); one per controller.

    Parameters
    ----------
    reference : Reference
    cross_track_m, heading_rad, time_s : float
        The bounds and how long they must be exceeded.
    window_m : float
        Half-width of the arc-length search around the tracked reference point (m).
    """

    def __init__(
        self,
        reference: Reference,
        cross_track_m: float,
        heading_rad: float,
        time_s: float,
        window_m: float,
    ) -> None:
        self.reference = reference
        self.cross_track_m = cross_track_m
        self.heading_rad = heading_rad
        self.time_s = time_s
        self.window_m = window_m
        self.out_of_bounds_s = 0.0
        self.last_cross_track_m = math.nan  # signed (left +) error of the last update

    def reset(self) -> None:
        """Forget the time spent out of bounds."""
        self.out_of_bounds_s = 0.0
        self.last_cross_track_m = math.nan

    def errors(self, pose: np.ndarray, tau_s: float) -> tuple[float, float]:
        """``(e_y, e_theta)`` of ``pose`` against the path near the reference point at
        ``tau_s`` (m, rad)."""
        ref = self.reference
        s_hint = ref.arc_length_at(tau_s)
        s_m, cross, _ = ref.project(float(pose[0]), float(pose[1]), s_hint, self.window_m)
        theta = float(ref.sample_at_s(float(s_m)).theta_rad)
        return float(cross), float(wrap_angle(float(pose[2]) - theta))

    def update(self, pose: np.ndarray, tau_s: float, dt_s: float) -> bool:
        """Account one step of ``dt_s`` at ``pose``; True while tracking is lost."""
        cross, heading = self.errors(pose, tau_s)
        self.last_cross_track_m = cross
        if (
            abs(cross) > self.cross_track_m
            or abs(heading) > self.heading_rad
            or not (math.isfinite(cross) and math.isfinite(heading))
        ):
            self.out_of_bounds_s += dt_s
        else:
            self.out_of_bounds_s = 0.0
        return self.out_of_bounds_s >= self.time_s - 1e-9 and self.out_of_bounds_s > 0.0
