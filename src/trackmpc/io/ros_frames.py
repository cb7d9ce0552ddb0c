"""Conversions between trackmpc's angles and times and the ROS 2 message representations.

Frames (REP 103): world X east, Y north, Z up (``map``); body x forward, y left, z up
(``base_link``).  Attitude is the Z-Y-X (yaw theta, pitch beta, roll gamma) Euler sequence,
intrinsic, so a positive pitch (about body +y, left) puts the nose down and a positive roll (about
body +x) lifts the left side -- the project's convention, and ROS's.  The unit quaternion
``q = q_z(theta) * q_y(beta) * q_x(gamma)``, stored ``(x, y, z, w)`` as in
``geometry_msgs/Quaternion``::

    w = cr cp cy + sr sp sy        x = sr cp cy - cr sp sy
    y = cr sp cy + sr cp sy        z = cr cp sy - sr sp cy          (c. = cos(./2), s. = sin(./2))

and back ``roll = atan2(2(w x + y z), 1 - 2(x^2 + y^2))``, ``pitch = asin(2(w y - z x))``,
``yaw = atan2(2(w z + x y), 1 - 2(y^2 + z^2))`` (yaw and roll in (-pi, pi], |pitch| <= pi/2).
NaN in gives NaN out, so a missing sensor value stays missing through a log.

Times: ``builtin_interfaces/Time`` is ``(sec, nanosec)``; a float time in seconds maps to integer
nanoseconds by rounding.
"""

from __future__ import annotations

from typing import Any

import numpy as np

__all__ = ["euler_from_quaternion", "ns_from_seconds", "quaternion_from_euler", "stamp"]


def quaternion_from_euler(yaw: Any, pitch: Any = 0.0, roll: Any = 0.0) -> np.ndarray:
    """Unit quaternion(s) ``(x, y, z, w)`` of Z-Y-X Euler angles (rad), shape ``(..., 4)``."""
    hy, hp, hr = (0.5 * np.asarray(a, dtype=float) for a in (yaw, pitch, roll))
    cy, sy, cp, sp, cr, sr = np.cos(hy), np.sin(hy), np.cos(hp), np.sin(hp), np.cos(hr), np.sin(hr)
    return np.stack(
        [
            sr * cp * cy - cr * sp * sy,
            cr * sp * cy + sr * cp * sy,
            cr * cp * sy - sr * sp * cy,
            cr * cp * cy + sr * sp * sy,
        ],
        axis=-1,
    )


def euler_from_quaternion(q: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(yaw, pitch, roll)`` (rad) of quaternion(s) ``(x, y, z, w)``, shape ``(..., 4)``."""
    q = np.asarray(q, dtype=float)
    x, y, z, w = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    roll = np.arctan2(2.0 * (w * x + y * z), 1.0 - 2.0 * (x * x + y * y))
    sin_pitch = 2.0 * (w * y - z * x)
    pitch = np.arcsin(np.where(np.isnan(sin_pitch), np.nan, np.clip(sin_pitch, -1.0, 1.0)))
    yaw = np.arctan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))
    return yaw, pitch, roll


def ns_from_seconds(t_s: float, offset_ns: int = 0) -> int:
    """Integer nanoseconds of a time in seconds (rounded), plus ``offset_ns``."""
    return int(offset_ns) + round(float(t_s) * 1e9)


def stamp(ns: int) -> dict[str, int]:
    """``builtin_interfaces/Time`` of a non-negative time in nanoseconds."""
    sec, nanosec = divmod(int(ns), 1_000_000_000)
    return {"sec": sec, "nanosec": nanosec}
