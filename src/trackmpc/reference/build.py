"""From waypoints to the sample table of a :class:`~trackmpc.reference.Reference`.

1. Waypoints ``(N, 2)`` or ``(N, 3)`` (X east, Y north[, Z up], m); consecutive waypoints closer
   than ``DUPLICATE_TOLERANCE_M`` in the horizontal plane are dropped (the first is kept).
2. A curve ``P(u)`` is fitted over the horizontal chord length ``u`` (a third column, Z, by the
   same spline): an interpolating cubic spline when ``smoothing == 0``, with the end tangents of
   the parabola through the three end points, otherwise a smoothing spline
   (``scipy.interpolate.splprep``, ``s = smoothing``: a bound on the squared residuals, m^2).
3. The curve is resampled evenly in horizontal arc length ``s`` (spacing ``<= sample_spacing_m``).
4. Heading ``theta(s) = atan2(y', x')`` from the spline derivative, unwrapped; curvature
   ``kappa(s)`` by Eq. 6 (:func:`trackmpc.model.feedforward.curvature`, positive for left turns).
5. Speed ``v(s) = min(v_d, sqrt(a_lat / |kappa|))`` when a lateral-acceleration limit is given,
   ``v = 0`` at the first sample (``start_at_rest``) and at the last (``stop_at_rest``), then
   limited by ``a_long`` in a forward and a backward pass on ``v^2``,
   ``v_i^2 <= v_j^2 + 2 a_long |s_i - s_j|`` (without ``a_long`` the ends keep ``v_d``).
   ``a_long`` defaults to 0.5 m/s^2, half the 1 m/s^2 the increment limit lets the track
   set-points reach (Eq. 22; Table 2: 0.1 m/s per 0.1 s; :func:`increment_limited_acceleration`),
   the other half being left to the feedback.
6. Time ``t(s) = t_0 + int ds / v``, exact for speed varying linearly in time between samples:
   ``dt_i = 2 ds_i / (v_i + v_{i+1})``.
7. With a terrain: Z (unless given as a third column) is the height of the fitted footprint plane
   under the vehicle centre and pitch/roll are :meth:`trackmpc.terrain.Terrain.resting_pose` at
   the path heading (pitch positive nose down, roll positive left side up); without one, 0.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

import numpy as np
from scipy.interpolate import BSpline, CubicSpline, make_interp_spline, splprep

from trackmpc.errors import InvalidReferenceError
from trackmpc.model.feedforward import curvature
from trackmpc.model.vehicle import VehicleParams
from trackmpc.terrain import AttitudeMethod, Terrain

__all__ = [
    "DEFAULT_MAX_LONGITUDINAL_ACCEL_MPS2",
    "DUPLICATE_TOLERANCE_M",
    "increment_limited_acceleration",
    "path_table",
    "speed_profile",
]

#: Consecutive waypoints closer than this (horizontal distance, m) are treated as duplicates.
DUPLICATE_TOLERANCE_M = 1e-6


def increment_limited_acceleration(
    max_increment_mps: float, period_s: float, share: float = 0.5
) -> float:
    """``share`` of the acceleration the increment limit lets the track set-points reach,
    ``max_increment_mps / period_s`` (m/s^2; module docstring)."""
    return share * max_increment_mps / period_s


#: Default longitudinal acceleration limit of the speed profile, also its start and stop ramps
#: (m/s^2): half of Table 2's increment limit, 0.1 m/s per 0.1 s (module docstring).
DEFAULT_MAX_LONGITUDINAL_ACCEL_MPS2 = increment_limited_acceleration(0.1, 0.1)
#: Oversampling of the fitted curve used to measure its arc length.
_ARC_OVERSAMPLE = 8


def path_table(
    waypoints: Any,
    speed_mps: float,
    smoothing: float,
    spacing_m: float,
    terrain: Terrain | None,
    vehicle: VehicleParams | None,
    a_lat: float | None,
    a_long: float | None,
    t0_s: float,
    method: AttitudeMethod | str,
    start_at_rest: bool = False,
    stop_at_rest: bool = False,
) -> dict[str, np.ndarray]:
    """The sample columns (keyword arguments of ``Reference``) of a path through waypoints.

    Steps 1-7 of the module docstring, for the arguments of
    :meth:`Reference.from_waypoints <trackmpc.reference.Reference.from_waypoints>` (in order,
    checked there); the waypoints are checked here.

    Raises
    ------
    InvalidReferenceError
        For bad waypoints.
    """
    pts = clean_waypoints(waypoints)
    curve, u_end = fit_curve(pts, smoothing)
    u = even_arc_parameter(curve, u_end, spacing_m)
    p, d = curve(u), curve(u, 1)
    xy = np.ascontiguousarray(p[:, :2])
    s = np.concatenate(([0.0], np.cumsum(np.hypot(*np.diff(xy, axis=0).T))))
    kappa = curvature(xy, s=s)  # Eq. 6
    v = speed_profile(s, kappa, speed_mps, a_lat, a_long, start_at_rest, stop_at_rest)
    t = t0_s + np.concatenate(([0.0], np.cumsum(2.0 * np.diff(s) / (v[:-1] + v[1:]))))
    theta = np.unwrap(np.arctan2(d[:, 1], d[:, 0]))
    z, pitch, roll = terrain_preview(xy, theta, terrain, vehicle, method)
    if pts.shape[1] == 3:
        z = p[:, 2]
    return {
        "t_s": t,
        "s_m": s,
        "x_m": xy[:, 0],
        "y_m": xy[:, 1],
        "z_m": z,
        "theta_rad": theta,
        "curvature_per_m": kappa,
        "speed_mps": v,
        "pitch_rad": pitch,
        "roll_rad": roll,
    }


def clean_waypoints(waypoints: Any) -> np.ndarray:
    """Validated (N, 2|3) float array with consecutive horizontal duplicates removed."""
    try:
        w = np.array(waypoints, dtype=float)
    except (TypeError, ValueError):
        raise InvalidReferenceError(
            "waypoints are not allowed: they must be a numeric (N, 2) or (N, 3) array"
        ) from None
    if w.ndim != 2 or w.shape[1] not in (2, 3):
        raise InvalidReferenceError(
            f"waypoints of shape {w.shape} are not allowed: an (N, 2) array of X, Y or an "
            "(N, 3) array of X, Y, Z (m) is needed"
        )
    bad_rows = np.flatnonzero(~np.all(np.isfinite(w), axis=1))
    if bad_rows.size:
        raise InvalidReferenceError(
            f"waypoints rows {bad_rows[:5].tolist()} contain NaN or inf: all must be finite"
        )
    step = np.hypot(*np.diff(w[:, :2], axis=0).T)
    w = w[np.concatenate(([True], step > DUPLICATE_TOLERANCE_M))]
    if len(w) < 2:
        raise InvalidReferenceError(
            "waypoints are not allowed: they have fewer than two distinct horizontal positions "
            "(zero total length); at least two distinct points are needed"
        )
    return w


def _end_tangent(p: np.ndarray, u: np.ndarray) -> np.ndarray:
    """dP/du at u[0] of the parabola through three points (non-uniform 3-point difference),
    scaled to unit horizontal speed (u is chord length)."""
    h1, h2 = u[1] - u[0], u[2] - u[1]
    d = (
        -(2 * h1 + h2) / (h1 * (h1 + h2)) * p[0]
        + (h1 + h2) / (h1 * h2) * p[1]
        - h1 / (h2 * (h1 + h2)) * p[2]
    )
    norm = float(np.hypot(d[0], d[1]))
    return d / norm if norm > 0 else d


def fit_curve(pts: np.ndarray, smoothing: float) -> tuple[Callable[..., np.ndarray], float]:
    """Spline P(u) over cumulative horizontal chord length; returns it and the end parameter."""
    u = np.concatenate(([0.0], np.cumsum(np.hypot(*np.diff(pts[:, :2], axis=0).T))))
    k = min(3, len(pts) - 1)
    if smoothing == 0.0:
        if k < 3:
            return make_interp_spline(u, pts, k=k), float(u[-1])
        # Clamped ends with the tangent of the parabola through the three end points: a
        # not-a-knot spline through sparse waypoints overshoots badly at the ends (measured: a
        # 45 m U-shaped route of 5 waypoints became 98 m, starting backwards), natural ends bend
        # the end heading of dense data (3.6 mrad on a 5 cm-sampled circle); this is
        # second-order accurate on dense data and tame on sparse waypoints.
        start = _end_tangent(pts[:3], u[:3])
        end = -_end_tangent(pts[::-1][:3], u[-1] - u[::-1][:3])
        return CubicSpline(u, pts, bc_type=((1, start), (1, end))), float(u[-1])
    (knots, coeffs, degree), _ = splprep(list(pts.T), u=u, k=k, s=smoothing)
    n_coef = len(knots) - degree - 1
    return BSpline(knots, np.column_stack([c[:n_coef] for c in coeffs]), degree), float(u[-1])


def even_arc_parameter(
    curve: Callable[..., np.ndarray], u_end: float, spacing: float
) -> np.ndarray:
    """Curve parameters of points evenly spaced (<= spacing) in horizontal arc length."""
    n_fine = max(16, _ARC_OVERSAMPLE * math.ceil(u_end / spacing)) + 1
    u_fine = np.linspace(0.0, u_end, n_fine)
    xy = curve(u_fine)[:, :2]
    s_fine = np.concatenate(([0.0], np.cumsum(np.hypot(*np.diff(xy, axis=0).T))))
    n = max(3, math.ceil(s_fine[-1] / spacing) + 1)  # Eq. 6 needs at least 3 points
    return np.interp(np.linspace(0.0, s_fine[-1], n), s_fine, u_fine)


def speed_profile(
    s: np.ndarray,
    kappa: np.ndarray,
    v_d: float,
    a_lat: float | None,
    a_long: float | None,
    start_at_rest: bool = False,
    stop_at_rest: bool = False,
) -> np.ndarray:
    """Speed v(s) (m/s): capped by the lateral-acceleration limit, at rest at the ends if asked,
    then rate-limited (step 5)."""
    v = np.full_like(s, v_d)
    if a_lat is not None:
        v = np.minimum(v, np.sqrt(a_lat / np.maximum(np.abs(kappa), 1e-12)))
    if a_long is None:
        return v
    if start_at_rest:
        v[0] = 0.0
    if stop_at_rest:
        v[-1] = 0.0
    v2 = v * v
    two_a_s = 2.0 * a_long * s
    # v_i^2 <= min_j (v_j^2 + 2 a |s_i - s_j|), split into j <= i (accelerate) and j >= i (brake)
    accel = two_a_s + np.minimum.accumulate(v2 - two_a_s)
    brake = -two_a_s + np.minimum.accumulate((v2 + two_a_s)[::-1])[::-1]
    limited = np.minimum(accel, brake)
    # keep v exactly where the limit does not bind (the cumulative sums carry round-off)
    return np.where(limited < v2 * (1.0 - 1e-12), np.sqrt(limited), v)


def terrain_preview(
    xy: np.ndarray,
    theta: np.ndarray,
    terrain: Terrain | None,
    vehicle: VehicleParams | None,
    method: AttitudeMethod | str,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Z, pitch and roll along the path (zeros without a terrain)."""
    if terrain is None:
        zeros = np.zeros(len(xy))
        return zeros, zeros, zeros
    vehicle = VehicleParams() if vehicle is None else vehicle
    z, pitch, roll = terrain.resting_pose(xy[:, 0], xy[:, 1], theta, vehicle, method)
    return np.asarray(z), np.asarray(pitch), np.asarray(roll)
