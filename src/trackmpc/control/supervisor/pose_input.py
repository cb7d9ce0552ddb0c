"""What the supervisor does to a measurement before the screen sees it.

* Lever arm: the GNSS antenna sits at ``VehicleParams.gnss_antenna_m`` in the body frame (x
  forward, y left, z up); the measured position is the antenna's, p_antenna = p_centre +
  R(theta, pitch, roll) l, so the centre is p_antenna - R l (:func:`trackmpc.model.kinematics.
  body_to_world`), with the measured attitude (or the last screened one when the IMU sample is
  unusable) and the measured heading (or the pose estimate's).
* Prediction interval: the time from the pose estimate to this measurement, from their
  timestamps when that is a plausible step, else one control period.
* Heading spread: how far a dead-reckoned heading may be off, from the spread of the physical
  yaw-rate gains of the slip map (the screen's outlier gate on the heading).
"""

from __future__ import annotations

import math
from dataclasses import replace
from typing import Any

import numpy as np

from trackmpc.control.supervisor.screen import finite
from trackmpc.interfaces import FixQuality, Measurement
from trackmpc.model.kinematics import body_to_world
from trackmpc.model.slip_map import SlipMap

__all__ = [
    "EMPTY_MEASUREMENT",
    "antenna_to_centre",
    "heading_spread",
    "prediction_dt",
    "rtk_fixed",
]

#: What the screen is given in place of something that is not a Measurement.
EMPTY_MEASUREMENT = Measurement(
    t_s=math.nan,
    x_m=math.nan,
    y_m=math.nan,
    theta_rad=math.nan,
    pitch_rad=math.nan,
    roll_rad=math.nan,
)


def rtk_fixed(m: Measurement) -> bool:
    """The measurement's fix is RTK fixed (a FixQuality or its string value; anything else,
    an unknown value included, is not)."""
    try:
        return FixQuality(m.fix_quality) is FixQuality.RTK_FIXED
    except ValueError:
        return False


def antenna_to_centre(
    m: Measurement,
    lever_m: tuple[float, float, float],
    pose: np.ndarray | None,
    attitude: np.ndarray,
) -> Measurement:
    """The measurement with its position moved from the GNSS antenna to the vehicle centre.

    Parameters
    ----------
    m : Measurement
        The measurement (anything else is returned unchanged).
    lever_m : tuple of 3 floats
        Antenna position in the body frame (m); all zero: ``m`` unchanged.
    pose : ndarray, shape (3,), or None
        The pose estimate, whose heading is used when the measured one is not finite.
    attitude : ndarray, shape (2,)
        [pitch, roll] (rad) used when the measured attitude is not finite.

    Returns
    -------
    Measurement
        ``m`` with x, y, z of the centre; unchanged when no heading is known.
    """
    if not (any(lever_m) and isinstance(m, Measurement)):
        return m
    theta = m.theta_rad
    if not finite(theta):
        theta = pose[2] if pose is not None else math.nan
    pitch, roll = (
        (m.pitch_rad, m.roll_rad)
        if finite(m.pitch_rad, m.roll_rad)
        else (float(attitude[0]), float(attitude[1]))
    )
    if not finite(theta):
        return m
    dx, dy, dz = body_to_world(float(theta), float(pitch), float(roll), lever_m)
    return replace(m, x_m=m.x_m - dx, y_m=m.y_m - dy, z_m=m.z_m - dz)


def prediction_dt(m: Any, pose_t_s: float | None, period_s: float, jump_factor: float) -> float:
    """Time from the pose estimate to this measurement (s).

    The timestamps' difference when it is a plausible step (0 < dt <= ``jump_factor`` periods),
    else the control period (stale, non-finite or jumping stamps, or no pose time yet).
    """
    t = m.t_s if isinstance(m, Measurement) else math.nan
    if pose_t_s is not None and finite(t):
        dt = float(t) - pose_t_s
        if 0.0 < dt <= jump_factor * period_s:
            return dt
    return period_s


def heading_spread(slip_map: SlipMap, last_u: np.ndarray, dt_s: float) -> float:
    """How far the predicted heading change over ``dt_s`` may be off (rad): the ideal yaw
    change of the applied command ``last_u`` = [v_sl, v_sr] (m/s) times the spread of the
    physical yaw-rate gains."""
    ideal = abs(float(last_u[1] - last_u[0])) / slip_map.track_gauge_m * dt_s
    return (slip_map.max_yaw_rate_gain - slip_map.min_yaw_rate_gain) * ideal
