"""Path curvature (paper Eq. 6) and curvature feed-forward track speeds (Eqs. 7-10).

Curvature of a planar path ``P(s) = [x(s), y(s)]`` (Eq. 6)::

    kappa = (x' y'' - y' x'') / ((x'^2 + y'^2)^(3/2) + delta)

with derivatives by central differences (second order, also on unevenly spaced points, with
one-sided second-order differences at the ends) and ``delta > 0`` a small guard against a
vanishing speed of the parameterisation.  Left turns (counter-clockwise) are positive.

Feed-forward for a desired speed ``v_d`` (Eqs. 7-10)::

    omega_ff = v_d kappa
    v_l,ff = v_d - (B/2) omega_ff,      v_r,ff = v_d + (B/2) omega_ff

The slip-aware variant inverts the ICR model (Eq. 3) with the estimated geometry::

    v_l = v_x - y_l omega,               v_r = v_x - y_r omega

where, for ``x_c != 0``, the commanded body speed is the reference forward speed.  With the ideal
geometry it reduces to Eqs. 9-10.  Both are clipped to the amplitude limits of Eq. 21.
"""

from __future__ import annotations

import numpy as np

from trackmpc.model.kinematics import ICR, track_speeds_for

__all__ = ["curvature", "feedforward_speeds", "path_derivatives"]

#: Default guard of Eq. 6 (same units as the speed of the parameterisation cubed).
DEFAULT_DELTA = 1e-9


def path_derivatives(
    points: np.ndarray, s: np.ndarray | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """First and second derivatives of a sampled path by central differences.

    Parameters
    ----------
    points : ndarray, shape (N, 2)
        Path points (m), N >= 3.
    s : ndarray, shape (N,), optional
        Path parameter at each point, strictly increasing.  Defaults to the cumulative chord
        length, which makes the derivatives those with respect to (approximate) arc length.

    Returns
    -------
    d1, d2 : ndarray, shape (N, 2)
        ``dP/ds`` and ``d^2P/ds^2``.
    """
    p = _check_points(points)
    if s is None:
        s = np.concatenate(([0.0], np.cumsum(np.linalg.norm(np.diff(p, axis=0), axis=1))))
    s = np.asarray(s, dtype=float)
    if s.shape != (p.shape[0],) or not np.all(np.diff(s) > 0):
        raise ValueError(
            "path parameter s is not allowed: it must have one strictly increasing value per point "
            "(repeated points give a zero chord; remove them)"
        )
    # numpy.gradient uses second-order central differences on non-uniform grids, and
    # second-order one-sided differences at the ends with edge_order=2.
    d1 = np.gradient(p, s, axis=0, edge_order=2)
    d2 = np.gradient(d1, s, axis=0, edge_order=2)
    return d1, d2


def curvature(
    points: np.ndarray, delta: float = DEFAULT_DELTA, s: np.ndarray | None = None
) -> np.ndarray:
    """Signed curvature of a sampled planar path (Eq. 6), 1/m, positive for left turns.

    Parameters
    ----------
    points : ndarray, shape (N, 2)
        Path points (m), N >= 3, consecutive points distinct.  Spacing may be uneven.
    delta : float
        The guard of Eq. 6, > 0.
    s : ndarray, shape (N,), optional
        Path parameter; the cumulative chord length by default.

    Returns
    -------
    ndarray, shape (N,)
    """
    if not (np.isfinite(delta) and delta > 0):
        raise ValueError(f"delta = {delta!r} is not allowed: Eq. 6 needs a finite delta > 0")
    d1, d2 = path_derivatives(points, s)
    num = d1[:, 0] * d2[:, 1] - d1[:, 1] * d2[:, 0]
    den = (d1[:, 0] ** 2 + d1[:, 1] ** 2) ** 1.5 + delta
    return num / den


def feedforward_speeds(
    speed_mps: np.ndarray | float,
    curvature_per_m: np.ndarray | float,
    track_gauge_m: float,
    max_speed_mps: float = np.inf,
    icr: ICR | None = None,
) -> np.ndarray:
    """Feed-forward track speeds ``[v_l,ff, v_r,ff]`` for a desired speed and path curvature.

    Parameters
    ----------
    speed_mps : float or ndarray, shape (M,)
        Desired forward speed v_d (m/s).
    curvature_per_m : float or ndarray, shape (M,)
        Path curvature kappa (1/m), positive to the left.
    track_gauge_m : float
        Track gauge B (m) for the paper's Eqs. 9-10.
    max_speed_mps : float
        Amplitude limit of Eq. 21; results are clipped to ``[-max, max]``.
    icr : ICR, optional
        Estimated ICR geometry.  When given, the slip-aware inversion is used instead of the
        ideal differential-drive relation.

    Returns
    -------
    ndarray, shape (M, 2) (or (2,) for scalar inputs)
        Left and right track speeds (m/s).
    """
    v_d = np.asarray(speed_mps, dtype=float)
    kappa = np.asarray(curvature_per_m, dtype=float)
    omega_ff = v_d * kappa  # Eq. 7
    geometry = ICR.ideal(track_gauge_m) if icr is None else icr
    v_l, v_r = track_speeds_for(v_d, omega_ff, geometry)  # Eqs. 8-10 / slip-aware inversion
    if (
        type(v_l) is np.ndarray
        and type(v_r) is np.ndarray
        and v_l.ndim == 1
        and v_l.shape == v_r.shape
    ):  # the horizon (every control step): np.stack and np.clip's dispatch cost more than this
        out = np.empty((v_l.shape[0], 2))
        out[:, 0] = v_l
        out[:, 1] = v_r
    else:
        out = np.stack(np.broadcast_arrays(v_l, v_r), axis=-1)
    if np.ndim(max_speed_mps) == 0 and max_speed_mps != 0.0:  # (a NaN limit: NaN either way)
        return np.minimum(np.maximum(out, -max_speed_mps), max_speed_mps)
    return np.clip(out, -max_speed_mps, max_speed_mps)  # zero bounds: np.clip's signed zero


def _check_points(points: np.ndarray) -> np.ndarray:
    p = np.asarray(points, dtype=float)
    if p.ndim != 2 or p.shape[1] != 2:
        raise ValueError(f"points of shape {p.shape} are not allowed: an (N, 2) array is needed")
    if p.shape[0] < 3:
        raise ValueError(f"{p.shape[0]} points are not allowed: curvature needs at least 3")
    if not np.all(np.isfinite(p)):
        raise ValueError("points are not allowed to contain NaN or inf")
    return p
