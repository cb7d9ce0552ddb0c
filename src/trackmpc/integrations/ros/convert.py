"""Conversions at the ROS edge that need no ROS: GNSS fixes, a local ENU frame, twists, paths.

* **WGS-84 to the map frame.**  A ``sensor_msgs/NavSatFix`` (latitude, longitude in degrees,
  ellipsoidal altitude in m) maps to the local East-North-Up frame of a configurable datum with
  ``pymap3d.geodetic2enu`` (exact ellipsoid geometry, no flat-earth approximation): X east,
  Y north, Z up, which is the REP 103/105 ``map`` frame the controller works in.
* **Fix quality.**  ROS's ``NavSatStatus`` has no RTK fixed/float distinction; receivers' drivers
  report RTK as ``STATUS_GBAS_FIX`` (ground-based augmentation) and carry the difference in the
  covariance.  So: ``GBAS`` with a 1-sigma horizontal accuracy up to ``rtk_fixed_max_sigma_m``
  (or unknown) is ``RTK_FIXED``, above it ``RTK_FLOAT``; ``SBAS`` is ``DGNSS``, ``FIX`` is
  ``SINGLE``, ``NO_FIX`` is ``NONE``.  The accuracy is ``sqrt((var_x + var_y) / 2)`` of the
  position covariance when its type is not ``UNKNOWN``, else NaN.
* **Twist for a differential-drive base.**  The body velocity of the track set-points with the
  *ideal* ICR geometry (``kinematics.body_velocity`` with ``ICR.ideal(B)``:
  ``v = (v_l + v_r) / 2``, ``omega = (v_r - v_l) / B``), so a base that turns a twist into
  wheel speeds with ``v -+ omega B / 2`` reproduces the set-points exactly.
* **A nav_msgs/Path as a Reference.**  A path whose poses are stamped is used as given (a
  planner's dense, timed path): time along it from the stamps (relative to the first pose), arc
  length as the cumulative chord, heading from the pose orientations (the chord direction if
  they are all the identity), curvature by Eq. 6 (``feedforward.curvature``), speed ds/dt, height
  from z, pitch and roll from the orientations.  An unstamped path (or a waypoint file) goes
  through :meth:`Reference.from_waypoints` at a given speed.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from trackmpc.errors import InvalidParameterError, InvalidReferenceError
from trackmpc.interfaces import FixQuality
from trackmpc.model.feedforward import curvature
from trackmpc.model.kinematics import ICR, body_velocity
from trackmpc.reference import DUPLICATE_TOLERANCE_M, Reference

__all__ = [
    "NAVSAT_STATUS",
    "LocalFrame",
    "fix_quality",
    "ideal_twist",
    "position_sigma",
    "read_waypoints",
    "reference_from_poses",
]

#: sensor_msgs/NavSatStatus.status
STATUS_NO_FIX, STATUS_FIX, STATUS_SBAS_FIX, STATUS_GBAS_FIX = -1, 0, 1, 2
#: FixQuality -> the NavSatStatus a receiver's driver reports for it.
NAVSAT_STATUS: dict[FixQuality, int] = {
    FixQuality.RTK_FIXED: STATUS_GBAS_FIX,
    FixQuality.RTK_FLOAT: STATUS_GBAS_FIX,
    FixQuality.DGNSS: STATUS_SBAS_FIX,
    FixQuality.SINGLE: STATUS_FIX,
    FixQuality.NONE: STATUS_NO_FIX,
}
_COVARIANCE_TYPE_UNKNOWN = 0


@dataclass(frozen=True)
class LocalFrame:
    """The local ENU frame (the ``map`` frame) at a WGS-84 datum.

    Attributes
    ----------
    latitude_deg, longitude_deg : float
        Datum (deg).
    altitude_m : float
        Datum ellipsoidal height (m).
    """

    latitude_deg: float
    longitude_deg: float
    altitude_m: float = 0.0

    def to_enu(
        self, latitude_deg: float, longitude_deg: float, altitude_m: float
    ) -> tuple[float, float, float]:
        """East, north, up (m) of a WGS-84 position."""
        import pymap3d

        e, n, u = pymap3d.geodetic2enu(
            latitude_deg,
            longitude_deg,
            altitude_m,
            self.latitude_deg,
            self.longitude_deg,
            self.altitude_m,
        )
        return float(e), float(n), float(u)

    def to_geodetic(self, east_m: float, north_m: float, up_m: float) -> tuple[float, float, float]:
        """Latitude, longitude (deg) and ellipsoidal height (m) of a local ENU position."""
        import pymap3d

        lat, lon, alt = pymap3d.enu2geodetic(
            east_m, north_m, up_m, self.latitude_deg, self.longitude_deg, self.altitude_m
        )
        return float(lat), float(lon), float(alt)


def position_sigma(covariance_type: int, covariance: Any) -> float:
    """Horizontal 1-sigma accuracy (m) of a NavSatFix covariance (module docstring); NaN when
    unknown."""
    cov = np.asarray(covariance, dtype=float).ravel()
    if int(covariance_type) == _COVARIANCE_TYPE_UNKNOWN or cov.size < 5:
        return math.nan
    variance = 0.5 * (cov[0] + cov[4])
    return float(math.sqrt(variance)) if math.isfinite(variance) and variance >= 0 else math.nan


def fix_quality(status: int, sigma_m: float, rtk_fixed_max_sigma_m: float) -> FixQuality:
    """The :class:`FixQuality` of a NavSatStatus and accuracy (module docstring)."""
    status = int(status)
    if status >= STATUS_GBAS_FIX:
        return FixQuality.RTK_FLOAT if sigma_m > rtk_fixed_max_sigma_m else FixQuality.RTK_FIXED
    if status == STATUS_SBAS_FIX:
        return FixQuality.DGNSS
    if status == STATUS_FIX:
        return FixQuality.SINGLE
    return FixQuality.NONE


def ideal_twist(v_sl_mps: float, v_sr_mps: float, track_gauge_m: float) -> tuple[float, float]:
    """``(v_x, omega)`` of track speeds with the ideal ICR geometry (module docstring)."""
    v_x, _, omega = body_velocity(v_sl_mps, v_sr_mps, ICR.ideal(track_gauge_m))
    return float(v_x), float(omega)


def read_waypoints(path: str | Path) -> np.ndarray:
    """Waypoints ``x, y[, z]`` (m) from a CSV file (``#`` comments; one header line allowed)."""
    path = Path(path)
    try:
        text = path.read_text().splitlines()
    except OSError as exc:
        raise InvalidParameterError(
            f"reference_file = {str(path)!r} is not allowed: {exc}"
        ) from None
    rows = [line for line in text if line.strip() and not line.lstrip().startswith("#")]
    if rows and not _numeric(rows[0]):
        rows = rows[1:]
    try:
        points = np.array([[float(v) for v in row.split(",")] for row in rows], dtype=float)
    except ValueError:
        raise InvalidParameterError(
            f"reference_file = {str(path)!r} is not allowed: every line "
            "must be 'x, y' or 'x, y, z' (m)"
        ) from None
    if points.ndim != 2 or points.shape[0] < 2 or points.shape[1] not in (2, 3):
        raise InvalidParameterError(
            f"reference_file = {str(path)!r} is not allowed: it needs "
            "at least two lines of 'x, y' or 'x, y, z' (m)"
        )
    return points


def _numeric(line: str) -> bool:
    try:
        [float(v) for v in line.split(",")]
    except ValueError:
        return False
    return True


def reference_from_poses(
    positions: Any, orientations: Any, stamps_ns: Any | None, speed_mps: float
) -> Reference:
    """A Reference from the poses of a nav_msgs/Path (module docstring).

    Parameters
    ----------
    positions : array_like, shape (N, 3)
        x, y, z (m, map frame).
    orientations : array_like, shape (N, 3)
        yaw, pitch, roll (rad) of each pose.
    stamps_ns : array_like of int, shape (N,), or None
        Pose stamps (ns); the path is timed when they are given, not all zero and strictly
        increasing over the distinct poses.
    speed_mps : float
        Speed for an untimed path (m/s).

    Returns
    -------
    Reference

    Raises
    ------
    InvalidReferenceError
        For fewer than two distinct positions or non-finite values.
    """
    p = np.asarray(positions, dtype=float).reshape(-1, 3)
    ypr = np.asarray(orientations, dtype=float).reshape(-1, 3)
    if p.shape[0] != ypr.shape[0] or not (np.all(np.isfinite(p)) and np.all(np.isfinite(ypr))):
        raise InvalidReferenceError(
            "reference path is not allowed: it must have finite "
            "positions and orientations, one of each per pose"
        )
    # consecutive poses at the same place carry no geometry (the rule of Reference.from_waypoints)
    keep = np.concatenate(([True], np.hypot(*np.diff(p[:, :2], axis=0).T) > DUPLICATE_TOLERANCE_M))
    p, ypr = p[keep], ypr[keep]
    stamps = None if stamps_ns is None else np.asarray(stamps_ns, dtype=np.int64)[keep]
    timed = (
        stamps is not None
        and len(stamps) >= 2
        and np.any(stamps != 0)
        and bool(np.all(np.diff(stamps) > 0))
    )
    if stamps is None or not timed:  # (timed implies stamps)
        return Reference.from_waypoints(p if np.any(p[:, 2] != 0) else p[:, :2], speed_mps)
    if len(p) < 3:
        raise InvalidReferenceError(
            "reference path is not allowed: a timed path needs at least "
            "three distinct poses (for its curvature)"
        )
    t = (stamps - stamps[0]) * 1e-9
    xy = np.ascontiguousarray(p[:, :2])
    s = np.concatenate(([0.0], np.cumsum(np.hypot(*np.diff(xy, axis=0).T))))
    if np.all(ypr == 0.0):  # identity orientations: the path carries no heading
        d = np.gradient(xy, s, axis=0, edge_order=2)
        theta = np.unwrap(np.arctan2(d[:, 1], d[:, 0]))
    else:
        theta = np.unwrap(ypr[:, 0])
    return Reference(
        t_s=t,
        s_m=s,
        x_m=xy[:, 0],
        y_m=xy[:, 1],
        z_m=p[:, 2],
        theta_rad=theta,
        curvature_per_m=curvature(xy, s=s),
        speed_mps=_speed_from_stamps(s, t),
        pitch_rad=ypr[:, 1],
        roll_rad=ypr[:, 2],
    )


def _speed_from_stamps(s: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Speed at each pose of a timed path (m/s), shape (n,).

    Interior poses: the second-order central difference ds/dt.  The two ends: the trapezoidal
    relation the reference builder times its samples with (``dt_i = 2 ds_i / (v_i + v_i+1)``,
    :mod:`trackmpc.reference.build`), so a path that starts or stops at rest gives 0 there
    rather than the first interval's mean speed.
    """
    v = np.gradient(s, t)
    if len(s) >= 3:
        v[0] = 2.0 * (s[1] - s[0]) / (t[1] - t[0]) - v[1]
        v[-1] = 2.0 * (s[-1] - s[-2]) / (t[-1] - t[-2]) - v[-2]
    return np.maximum(v, 0.0)
