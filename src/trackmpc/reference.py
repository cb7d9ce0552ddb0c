"""Reference trajectories: waypoints or built-in shapes -> a time-parameterised path with preview.

Construction (:meth:`Reference.from_waypoints`)
-----------------------------------------------
1. Waypoints ``(N, 2)`` or ``(N, 3)`` (X east, Y north[, Z up], m).  Consecutive waypoints closer
   than ``DUPLICATE_TOLERANCE_M`` in the horizontal plane are dropped (the first is kept).
2. A curve ``P(u)`` is fitted over the horizontal chord length ``u``: an interpolating cubic
   spline (clamped ends, see below) when ``smoothing == 0``, otherwise a smoothing spline
   (``scipy.interpolate.splprep`` with ``s = smoothing``, an upper bound on the sum of squared
   residuals in m^2).  A third column (Z) is fitted by the same spline.  The interpolating
   spline's end tangents are those of the parabola through the three end points (not-a-knot
   ends overshoot on sparse waypoints).
3. The curve is resampled evenly in horizontal arc length ``s`` (spacing ``<= sample_spacing_m``).
4. Heading ``theta(s) = atan2(y', x')`` from the spline derivative, unwrapped (continuous, not
   wrapped to (-pi, pi]); curvature ``kappa(s)`` by Eq. 6 (:func:`trackmpc.feedforward.curvature`,
   positive for left turns).
5. Speed ``v(s) = min(v_d, sqrt(a_lat / |kappa|))`` when a lateral-acceleration limit is given,
   then limited in ``dv/dt`` by ``a_long`` with a forward and a backward pass on ``v^2``
   (``v_i^2 <= v_j^2 + 2 a_long |s_i - s_j|``), so the vehicle brakes before and accelerates after
   a tight curve.
6. Time ``t(s) = t_0 + int ds / v``, exact for speed varying linearly in time between samples:
   ``dt_i = 2 ds_i / (v_i + v_{i+1})``.
7. With a terrain: Z (unless given as a third column) is the height of the fitted footprint plane
   under the vehicle centre and pitch/roll are :meth:`trackmpc.terrain.Terrain.resting_pose` at the
   path heading (pitch positive nose down, roll positive left side up); without one they are 0.

The path is always driven forwards: reversing is not supported.  A waypoint sequence that doubles
back gives either a tight loop in the spline or, for collinear waypoints, a cusp (a heading jump
of ~180 deg); :class:`~trackmpc.control.controller.TrackingController` rejects a reference with a
cusp at construction, naming its arc length.

Look-ups
--------
All samples live in one precomputed table; :meth:`Reference.sample` and
:meth:`Reference.horizon` are a ``searchsorted`` plus one linear interpolation of the table rows
(a few microseconds; scalar queries use ``bisect`` on a list and one table column, with the same
arithmetic).  :meth:`Reference.project` of one point with a hint works on slices of the segments
in the window; many points are processed in cache-sized chunks.  Outside ``[start_time_s, end_time_s]`` the sample is the first / last
point with speed 0 (the path has not started / has ended).
"""

from __future__ import annotations

import inspect
import math
from bisect import bisect_left, bisect_right
from collections.abc import Callable
from dataclasses import dataclass
from enum import Enum
from typing import Any

import numpy as np
from scipy.interpolate import BSpline, CubicSpline, make_interp_spline, splprep
from scipy.spatial import cKDTree

from trackmpc.feedforward import curvature
from trackmpc.terrain import AttitudeMethod, Terrain
from trackmpc.vehicle import InvalidParameterError, VehicleParams

__all__ = [
    "InvalidReferenceError",
    "Reference",
    "ReferenceSample",
    "ReferenceShape",
    "reference_from_shape",
    "shape_waypoints",
]

#: Consecutive waypoints closer than this (horizontal distance, m) are treated as duplicates.
DUPLICATE_TOLERANCE_M = 1e-6
#: Half-width of the local search of :meth:`Reference.project` when only a hint is given (m).
DEFAULT_PROJECT_WINDOW_M = 5.0
#: Default longitudinal acceleration limit of the speed profile (m/s^2).
DEFAULT_MAX_LONGITUDINAL_ACCEL_MPS2 = 0.5
#: Oversampling of the fitted curve used to measure its arc length.
_ARC_OVERSAMPLE = 8
#: Nearest path points examined per query by the global search of :meth:`Reference.project`.
_PROJECT_NEIGHBOURS = 8
#: Query points per chunk of a vectorised windowed :meth:`Reference.project` (cache-sized).
_PROJECT_CHUNK = 256

_COLUMNS = ("t_s", "s_m", "x_m", "y_m", "z_m", "theta_rad", "curvature_per_m", "speed_mps",
            "pitch_rad", "roll_rad")
_T, _S, _SPEED = 0, 1, 7
_N_COLS = len(_COLUMNS)
#: Distinct (n_steps, period_s) pairs whose horizon time offsets a Reference keeps.
_MAX_CACHED_HORIZONS = 16
#: Python types taken by the scalar fast paths (np.float64 is a float subclass, bool an int one).
_REAL = (float, int)


class InvalidReferenceError(InvalidParameterError):
    """Waypoints, shape parameters or look-up arguments outside the allowed set."""


class ReferenceShape(str, Enum):
    """Built-in reference shapes (see :func:`shape_waypoints`)."""

    STRAIGHT = "straight"
    ARC = "arc"
    S_CURVE = "s_curve"
    FIGURE_EIGHT = "figure_eight"
    CIRCLE = "circle"
    ORCHARD_ROWS = "orchard_rows"


@dataclass(frozen=True, kw_only=True)
class ReferenceSample:
    """Reference values at a set of query times, each an ndarray of the query's shape.

    Attributes
    ----------
    t_s : query time (s); s_m : arc length (m); x_m, y_m, z_m : world position (m);
    theta_rad : heading, unwrapped (rad); curvature_per_m : path curvature, left positive (1/m);
    speed_mps : reference speed (m/s), 0 outside the reference's time span;
    pitch_rad, roll_rad : terrain attitude preview (rad).
    """

    t_s: np.ndarray
    s_m: np.ndarray
    x_m: np.ndarray
    y_m: np.ndarray
    z_m: np.ndarray
    theta_rad: np.ndarray
    curvature_per_m: np.ndarray
    speed_mps: np.ndarray
    pitch_rad: np.ndarray
    roll_rad: np.ndarray

    @property
    def pose(self) -> np.ndarray:
        """``[x, y, theta]`` per sample, shape (..., 3)."""
        return np.stack((self.x_m, self.y_m, self.theta_rad), axis=-1)

    def __len__(self) -> int:
        return int(np.size(self.t_s))


def _new_sample(columns: Any) -> ReferenceSample:
    """A :class:`ReferenceSample` of the ``_COLUMNS`` values in order, built without the keyword
    ``__init__`` of the frozen dataclass (a third of a horizon look-up's time).  Equivalent to
    ``ReferenceSample(**dict(zip(_COLUMNS, columns)))``: the class has no ``__post_init__`` and no
    slots (keep it so, or drop this shortcut)."""
    sample = object.__new__(ReferenceSample)
    sample.__dict__.update(zip(_COLUMNS, columns))
    return sample


def _number(name: str, value: Any, *, minimum: float | None = None, strict: bool = True,
            optional: bool = False) -> float | None:
    """Validate a finite scalar, optionally bounded below; ``None`` passes when optional."""
    if value is None and optional:
        return None
    try:
        out = float(value)
    except (TypeError, ValueError):
        out = math.nan
    bad = not math.isfinite(out) or (minimum is not None and (
        out <= minimum if strict else out < minimum))
    if bad:
        bound = "" if minimum is None else f" {'>' if strict else '>='} {minimum:g}"
        none = " or None" if optional else ""
        raise InvalidReferenceError(
            f"{name} = {value!r} is not allowed: it must be a finite number{bound}{none}")
    return out


class Reference:
    """A planar path sampled densely in arc length, with time, speed and terrain preview.

    Build it with :meth:`from_waypoints` or :meth:`from_shape`; the constructor takes the sample
    table directly (each argument an array of shape (M,), M >= 2, ``t_s`` and ``s_m`` strictly
    increasing) and is meant for tools that already have one.
    """

    def __init__(self, *, t_s: Any, s_m: Any, x_m: Any, y_m: Any, theta_rad: Any,
                 curvature_per_m: Any, speed_mps: Any, z_m: Any = None, pitch_rad: Any = None,
                 roll_rad: Any = None) -> None:
        given = dict(t_s=t_s, s_m=s_m, x_m=x_m, y_m=y_m, z_m=z_m, theta_rad=theta_rad,
                     curvature_per_m=curvature_per_m, speed_mps=speed_mps, pitch_rad=pitch_rad,
                     roll_rad=roll_rad)
        n = np.size(t_s)
        cols = [self._column(name, given[name], n) for name in _COLUMNS]
        table = np.column_stack(cols)
        for k in (_T, _S):
            if not np.all(np.diff(table[:, k]) > 0):
                raise InvalidReferenceError(
                    f"Reference.{_COLUMNS[k]} is not allowed: it must be strictly increasing")
        table.setflags(write=False)
        self._table = table
        self._lookup = {key: self._lookup_table(table, key) for key in (_T, _S)}
        # the interior key values as Python lists: bisect on them is the scalar searchsorted
        self._interior = {key: self._lookup[key][2].tolist() for key in (_T, _S)}
        px, py = np.ascontiguousarray(table[:, 2]), np.ascontiguousarray(table[:, 3])
        dx, dy = np.diff(px), np.diff(py)
        self._segments = (px[:-1], py[:-1], dx, dy, 1.0 / (dx * dx + dy * dy), np.hypot(dx, dy))
        self._steps: dict[int, np.ndarray] = {}
        self._offsets: dict[tuple[int, float], np.ndarray] = {}
        self._tree: cKDTree | None = None

    @staticmethod
    def _column(name: str, value: Any, n: int) -> np.ndarray:
        if value is None and name in ("z_m", "pitch_rad", "roll_rad"):
            return np.zeros(n)
        col = np.asarray(value, dtype=float)
        if col.shape != (n,) or n < 2 or not np.all(np.isfinite(col)):
            raise InvalidReferenceError(
                f"Reference.{name} of shape {col.shape} is not allowed: it must be {n} >= 2 "
                "finite values, one per sample")
        return col

    @staticmethod
    def _lookup_table(table: np.ndarray, key: int) -> tuple[float, float, np.ndarray, np.ndarray]:
        """Precomputed interpolation data for look-ups by column ``key`` (time or arc length).

        Returns the first and last key value, the interior key values (whose ``searchsorted``
        is directly the segment index, no clipping needed) and a contiguous (20, M - 1) array
        stacking each segment's start values on the slopes of every column w.r.t. the key, so one
        ``take`` gathers all a look-up needs.
        """
        cols = table.T
        delta = np.diff(cols, axis=1)
        stacked = np.ascontiguousarray(np.vstack((cols[:, :-1], delta / delta[key])))
        grid = cols[key]
        return float(grid[0]), float(grid[-1]), np.ascontiguousarray(grid[1:-1]), stacked

    # ------------------------------------------------------------------ construction

    @classmethod
    def from_waypoints(cls, waypoints: Any, speed_mps: float, *, smoothing: float = 0.0,
                       sample_spacing_m: float = 0.05, terrain: Terrain | None = None,
                       vehicle: VehicleParams | None = None,
                       max_lateral_accel_mps2: float | None = None,
                       max_longitudinal_accel_mps2: float | None =
                       DEFAULT_MAX_LONGITUDINAL_ACCEL_MPS2,
                       start_time_s: float = 0.0,
                       attitude_method: AttitudeMethod | str = AttitudeMethod.PATCH_PLANE
                       ) -> "Reference":
        """Fit, resample and time-parameterise a path through waypoints (module docstring).

        Parameters
        ----------
        waypoints : array_like, shape (N, 2) or (N, 3)
            X, Y (and Z) in metres, at least two distinct horizontal positions, all finite.
        speed_mps : float
            Desired speed v_d (m/s), > 0.  The path is driven forwards.
        smoothing : float
            0 interpolates the waypoints; > 0 is the ``splprep`` smoothing bound (m^2).
        sample_spacing_m : float
            Largest arc-length spacing of the resampled path (m), > 0.
        terrain : Terrain, optional
            Source of Z (if not given as a third column), pitch and roll.
        vehicle : VehicleParams, optional
            Footprint for the terrain attitude; ``VehicleParams()`` by default.
        max_lateral_accel_mps2 : float, optional
            Lateral acceleration limit a_lat (m/s^2), > 0; None keeps v = v_d everywhere.
        max_longitudinal_accel_mps2 : float, optional
            Limit on |dv/dt| used to smooth the speed profile (m/s^2), > 0; None disables it.
        start_time_s : float
            Time of the first sample (s).
        attitude_method : AttitudeMethod or str
            Footprint plane fit used for the terrain preview.

        Raises
        ------
        InvalidReferenceError
            For bad waypoints or parameters; the message names the argument and what is allowed.
        """
        speed = _number("speed_mps", speed_mps, minimum=0.0)
        spacing = _number("sample_spacing_m", sample_spacing_m, minimum=0.0)
        smooth = _number("smoothing", smoothing, minimum=0.0, strict=False)
        a_lat = _number("max_lateral_accel_mps2", max_lateral_accel_mps2, minimum=0.0,
                        optional=True)
        a_long = _number("max_longitudinal_accel_mps2", max_longitudinal_accel_mps2,
                         minimum=0.0, optional=True)
        t0 = _number("start_time_s", start_time_s)
        if terrain is not None and not isinstance(terrain, Terrain):
            raise InvalidReferenceError(
                f"terrain = {terrain!r} is not allowed: it must be a trackmpc.terrain.Terrain "
                "or None")
        pts = _clean_waypoints(waypoints)
        curve, u_end = _fit_curve(pts, smooth)
        u = _even_arc_parameter(curve, u_end, spacing)
        p, d = curve(u), curve(u, 1)
        xy = np.ascontiguousarray(p[:, :2])
        s = np.concatenate(([0.0], np.cumsum(np.hypot(*np.diff(xy, axis=0).T))))
        kappa = curvature(xy, s=s)  # Eq. 6
        v = _speed_profile(s, kappa, speed, a_lat, a_long)
        t = t0 + np.concatenate(([0.0], np.cumsum(2.0 * np.diff(s) / (v[:-1] + v[1:]))))
        theta = np.unwrap(np.arctan2(d[:, 1], d[:, 0]))
        z, pitch, roll = _terrain_preview(xy, theta, terrain, vehicle, attitude_method)
        if pts.shape[1] == 3:
            z = p[:, 2]
        return cls(t_s=t, s_m=s, x_m=xy[:, 0], y_m=xy[:, 1], z_m=z, theta_rad=theta,
                   curvature_per_m=kappa, speed_mps=v, pitch_rad=pitch, roll_rad=roll)

    @classmethod
    def from_shape(cls, shape: ReferenceShape | str, speed_mps: float, **kwargs: Any
                   ) -> "Reference":
        """Same as :func:`reference_from_shape`."""
        return reference_from_shape(shape, speed_mps, **kwargs)

    # ------------------------------------------------------------------ properties

    def _col(self, k: int) -> np.ndarray:
        return self._table[:, k]

    @property
    def t_s(self) -> np.ndarray:
        """Time of each sample (s), shape (M,)."""
        return self._col(0)

    @property
    def s_m(self) -> np.ndarray:
        """Arc length of each sample (m), shape (M,)."""
        return self._col(1)

    @property
    def points(self) -> np.ndarray:
        """Horizontal path points (m), shape (M, 2)."""
        return self._table[:, 2:4]

    @property
    def z_m(self) -> np.ndarray:
        """Height of each sample (m), shape (M,)."""
        return self._col(4)

    @property
    def theta_rad(self) -> np.ndarray:
        """Unwrapped heading of each sample (rad), shape (M,)."""
        return self._col(5)

    @property
    def curvature_per_m(self) -> np.ndarray:
        """Curvature of each sample (1/m, left positive), shape (M,)."""
        return self._col(6)

    @property
    def speed_mps(self) -> np.ndarray:
        """Speed profile (m/s), shape (M,)."""
        return self._col(7)

    @property
    def pitch_rad(self) -> np.ndarray:
        """Terrain pitch preview (rad), shape (M,)."""
        return self._col(8)

    @property
    def roll_rad(self) -> np.ndarray:
        """Terrain roll preview (rad), shape (M,)."""
        return self._col(9)

    @property
    def length_m(self) -> float:
        """Total horizontal arc length (m)."""
        return float(self._table[-1, _S])

    @property
    def start_time_s(self) -> float:
        """Time of the first sample (s)."""
        return float(self._table[0, _T])

    @property
    def end_time_s(self) -> float:
        """Time of the last sample (s)."""
        return float(self._table[-1, _T])

    @property
    def duration_s(self) -> float:
        """Time to drive the whole path (s)."""
        return self.end_time_s - self.start_time_s

    def __len__(self) -> int:
        return self._table.shape[0]

    def __repr__(self) -> str:
        return (f"Reference(length_m={self.length_m:.3f}, duration_s={self.duration_s:.3f}, "
                f"samples={len(self)})")

    # ------------------------------------------------------------------ look-ups

    def _rows(self, key: int, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Columns (10, n) linearly interpolated at ``q`` (1-D) of column ``key``, clamped to
        the ends, and the clamped query.  Kept to a handful of NumPy calls: the controller calls
        this every cycle."""
        first, last, interior, stacked = self._lookup[key]
        qc = np.minimum(np.maximum(q, first), last)
        seg = stacked.take(interior.searchsorted(qc, side="right"), axis=1)
        n_cols = len(_COLUMNS)
        return seg[:n_cols] + (qc - seg[key]) * seg[n_cols:], qc

    def _row(self, key: int, q: float) -> tuple[np.ndarray, float]:
        """:meth:`_rows` for one finite query: the columns (10,) and the clamped query, with a
        ``bisect`` on a list for the ``searchsorted`` (same segment, same arithmetic)."""
        first, last, _, stacked = self._lookup[key]
        qc = min(max(q, first), last)
        seg = stacked[:, bisect_right(self._interior[key], qc)]
        return seg[:_N_COLS] + (qc - seg[key]) * seg[_N_COLS:], qc

    def _pack(self, cols: np.ndarray, shape: tuple[int, ...]) -> ReferenceSample:
        if not shape:
            return _new_sample(c[0] for c in cols)
        if len(shape) != 1:
            cols = cols.reshape((len(_COLUMNS),) + shape)
        return _new_sample(cols)

    def sample(self, t_s: Any) -> ReferenceSample:
        """Reference at time(s) ``t_s`` (s), scalar or any array shape.

        Beyond the end the last point is returned with speed 0; before the start, the first
        point with speed 0.  ``t_s`` in the sample is the query time.
        """
        if isinstance(t_s, _REAL):
            q = float(t_s)
            if math.isfinite(q):  # NaN keeps the array path's semantics
                cols, clamped = self._row(_T, q)
                cols[_T] = q
                if q != clamped:
                    cols[_SPEED] *= 0.0  # outside the time span the reference stands still
                return _new_sample(cols)  # its items are NumPy float scalars, as below
        q = np.asarray(t_s, dtype=float)
        flat = q.reshape(-1)
        cols, clamped = self._rows(_T, flat)
        cols[_T] = flat
        cols[_SPEED] *= flat == clamped  # outside the time span the reference stands still
        return self._pack(cols, q.shape)

    def horizon(self, t0_s: float, n_steps: int, period_s: float) -> ReferenceSample:
        """Reference at ``t0_s + i * period_s`` for ``i = 0 .. n_steps`` (n_steps + 1 samples)."""
        try:  # i * period_s for a validated (n_steps, period_s) pair seen before
            offsets = self._offsets.get((n_steps, period_s))
        except TypeError:  # an unhashable period_s (e.g. an array)
            offsets = None
        if offsets is None:
            steps = self._steps.get(n_steps)
            if steps is None:
                if isinstance(n_steps, bool) or not isinstance(n_steps, (int, np.integer)) \
                        or n_steps < 0:
                    raise InvalidReferenceError(
                        f"n_steps = {n_steps!r} is not allowed: it must be an integer >= 0")
                steps = self._steps.setdefault(int(n_steps),
                                               np.arange(n_steps + 1, dtype=float))
            if not 0.0 < period_s < math.inf:
                raise InvalidReferenceError(
                    f"period_s = {period_s!r} is not allowed: it must be a finite number > 0")
            offsets = steps * period_s
            if isinstance(period_s, _REAL):
                if len(self._offsets) >= _MAX_CACHED_HORIZONS:
                    self._offsets.clear()
                offsets.setflags(write=False)
                self._offsets[(n_steps, period_s)] = offsets
        q = t0_s + offsets
        first, last, interior, stacked = self._lookup[_T]
        if q.ndim == 1 and q[0] >= first and q[-1] <= last:
            # the whole horizon inside the time span (q is increasing): what sample() computes,
            # without the clamping and the speed zeroing that are identities here
            seg = stacked.take(interior.searchsorted(q, side="right"), axis=1)
            cols = seg[_N_COLS:]  # in place: seg[:n] + (q - seg[key]) * seg[n:], no temporaries
            cols *= q - seg[_T]
            cols += seg[:_N_COLS]
            cols[_T] = q
            return _new_sample(cols)
        return self.sample(q)

    def sample_at_s(self, s_m: Any) -> ReferenceSample:
        """Reference at arc length(s) ``s_m`` (m), clamped to ``[0, length_m]``.

        The sample's ``t_s`` is the time the reference passes that point; speed is not zeroed.
        """
        if isinstance(s_m, _REAL) and math.isfinite(float(s_m)):
            return _new_sample(self._row(_S, float(s_m))[0])
        q = np.asarray(s_m, dtype=float)
        return self._pack(self._rows(_S, q.reshape(-1))[0], q.shape)

    def project(self, x: Any, y: Any, s_hint_m: Any = None, window_m: float | None = None
                ) -> tuple[Any, Any, Any]:
        """Closest point on the path to world point(s) ``(x, y)``.

        Parameters
        ----------
        x, y : float or ndarray, shape (P,)
            Query position(s) (m).
        s_hint_m : float or ndarray, shape (P,), optional
            Arc length (m) near which to search; without it the whole path is searched.
        window_m : float, optional
            Half-width of the local search around the hint (m), > 0;
            ``DEFAULT_PROJECT_WINDOW_M`` by default.  Needs ``s_hint_m``.

        Returns
        -------
        s_m : arc length of the closest point (m), in ``[0, length_m]``.
        cross_track_m : signed lateral offset (m), positive when the point is left of the path
            (the component of the offset normal to the path segment; beyond the ends the
            along-track overshoot is not included).
        index : index ``j`` of the path segment ``points[j] -> points[j + 1]`` holding the point.
        Scalars for scalar inputs, arrays of the broadcast shape otherwise.
        """
        if s_hint_m is not None:
            window = _number("window_m", DEFAULT_PROJECT_WINDOW_M if window_m is None
                             else window_m, minimum=0.0)
            if isinstance(x, _REAL) and isinstance(y, _REAL) and isinstance(s_hint_m, _REAL):
                fx, fy, fh = float(x), float(y), float(s_hint_m)
                if math.isfinite(fx + fy + fh):  # one point: slices instead of gathers
                    found = self._project_window_scalar(fx, fy, fh, window)
                    if found is not None:
                        return found
        elif window_m is None and isinstance(x, _REAL) and isinstance(y, _REAL):
            fx, fy = float(x), float(y)
            if math.isfinite(fx + fy):
                return self._project_global_scalar(fx, fy)
        hint = np.nan if s_hint_m is None else s_hint_m
        px, py, hint = np.broadcast_arrays(*(np.asarray(v, dtype=float) for v in (x, y, hint)))
        shape = px.shape
        px, py, hint = px.reshape(-1, 1), py.reshape(-1, 1), hint.reshape(-1, 1)
        if s_hint_m is None:
            if window_m is not None:
                raise InvalidReferenceError(
                    f"window_m = {window_m!r} is not allowed without s_hint_m: give a hint or "
                    "leave window_m as None for a global search")
            segments = self._global_candidates(px, py)
            s, cross, index = self._closest(px, py, segments)
        else:
            s, cross, index = self._closest_in_windows(px, py, hint, window)
        out = (s.reshape(shape), cross.reshape(shape), index.reshape(shape))
        if not shape:
            return float(out[0]), float(out[1]), int(out[2])
        return out

    def _project_window_scalar(self, px: float, py: float, hint: float, window: float
                               ) -> tuple[float, float, int] | None:
        """:meth:`project` of one finite point with a hint: the candidate segments of
        :meth:`_window_candidates` are one contiguous range, so they are slices (no gathers) and
        the arithmetic of :meth:`_closest` runs on them as is (same result, same tie-break).
        None when the window holds no segment (left to the general path)."""
        interior = self._interior[_S]
        lo = bisect_right(interior, hint - window)
        hi = bisect_left(interior, hint + window)
        if hi < lo:
            return None
        seg = slice(lo, hi + 1)
        best, frac, cross = self._closest_one(px, py, *(a[seg] for a in self._segments[:5]))
        j = lo + best
        length = self._segments[5][j]
        return float(self._table[j, _S] + frac * length), float(cross / length), j

    def _project_global_scalar(self, px: float, py: float) -> tuple[float, float, int]:
        """:meth:`project` of one finite point without a hint: the candidates of
        :meth:`_global_candidates` for one point, then the arithmetic of :meth:`_closest`."""
        if self._tree is None:
            self._tree = cKDTree(self.points)
        near = np.asarray(self._tree.query((px, py), k=min(_PROJECT_NEIGHBOURS, len(self)))[1])
        near = near.reshape(-1)
        seg = np.concatenate((near - 1, near))
        seg = np.minimum(np.maximum(seg, 0, out=seg), len(self) - 2, out=seg)  # np.clip, faster
        best, frac, cross = self._closest_one(px, py, *(a.take(seg) for a in self._segments[:5]))
        j = int(seg[best])
        length = self._segments[5][j]
        return float(self._table[j, _S] + frac * length), float(cross / length), j

    @staticmethod
    def _closest_one(px: float, py: float, x0: np.ndarray, y0: np.ndarray, sx: np.ndarray,
                     sy: np.ndarray, inv_len2: np.ndarray) -> tuple[int, Any, Any]:
        """:meth:`_closest` for one point over candidate segments given by their start, step
        and inverse squared length (C,): position of the best candidate, its fraction along the
        segment and the cross product (the signed distance times the segment length)."""
        ex, ey = px - x0, py - y0
        frac = np.minimum(np.maximum((ex * sx + ey * sy) * inv_len2, 0.0), 1.0)
        ex -= frac * sx
        ey -= frac * sy
        best = int(np.argmin(ex * ex + ey * ey))
        return best, frac[best], (sx[best] * ey[best] - sy[best] * ex[best])

    def _global_candidates(self, px: np.ndarray, py: np.ndarray) -> np.ndarray:
        """Segments adjacent to the nearest path points of each query, shape (P, 2k)."""
        if self._tree is None:
            self._tree = cKDTree(self.points)
        k = min(_PROJECT_NEIGHBOURS, len(self))
        _, near = self._tree.query(np.column_stack((px[:, 0], py[:, 0])), k=k)
        near = np.asarray(near).reshape(len(px), k)
        return np.clip(np.concatenate((near - 1, near), axis=1), 0, len(self) - 2)

    def _closest_in_windows(self, px: np.ndarray, py: np.ndarray, hint: np.ndarray,
                            window: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """:meth:`_closest` over :meth:`_window_candidates`, in chunks of query points.

        The (P, C) work arrays of a whole run (thousands of points times a few hundred
        candidates) do not fit in cache; chunks of ``_PROJECT_CHUNK`` points do, which is
        several times faster.  A chunk's candidate rows may be shorter than the whole call's
        (the span is the chunk's widest window); the extra entries only repeat the last segment
        of a window, so the result is the same.
        """
        n = len(px)
        step = _PROJECT_CHUNK
        if n <= step:
            return self._closest(px, py, self._window_candidates(hint, window))
        parts = [self._closest(px[i:i + step], py[i:i + step],
                               self._window_candidates(hint[i:i + step], window))
                 for i in range(0, n, step)]
        return tuple(np.concatenate(p) for p in zip(*parts))  # type: ignore[return-value]

    def _window_candidates(self, hint: np.ndarray, window: float) -> np.ndarray:
        """All segments overlapping ``[hint - window, hint + window]``, shape (P, C)."""
        interior = self._lookup[_S][2]  # searchsorted on it gives segment indices directly
        lo = np.searchsorted(interior, hint[:, 0] - window, side="right")
        hi = np.searchsorted(interior, hint[:, 0] + window, side="left")
        span = int(np.max(hi - lo)) + 1
        return np.minimum(lo[:, None] + np.arange(span), hi[:, None])

    def _closest(self, px: np.ndarray, py: np.ndarray, seg: np.ndarray
                 ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Best of the candidate segments ``seg`` (P, C) for each query point (P, 1)."""
        x0, y0, dx, dy, inv_len2, length = self._segments
        ex, ey = px - x0.take(seg), py - y0.take(seg)
        sx, sy = dx.take(seg), dy.take(seg)
        frac = np.minimum(np.maximum((ex * sx + ey * sy) * inv_len2.take(seg), 0.0), 1.0)
        ex -= frac * sx
        ey -= frac * sy
        rows = np.arange(len(seg))
        best = np.argmin(ex * ex + ey * ey, axis=1)
        j, f = seg[rows, best], frac[rows, best]
        cross = (sx[rows, best] * ey[rows, best] - sy[rows, best] * ex[rows, best]) / length[j]
        return self._table[j, _S] + f * length[j], cross, j


# ---------------------------------------------------------------------- construction helpers


def _clean_waypoints(waypoints: Any) -> np.ndarray:
    """Validated (N, 2|3) float array with consecutive horizontal duplicates removed."""
    try:
        w = np.array(waypoints, dtype=float)
    except (TypeError, ValueError):
        raise InvalidReferenceError(
            "waypoints are not allowed: they must be a numeric (N, 2) or (N, 3) array") from None
    if w.ndim != 2 or w.shape[1] not in (2, 3):
        raise InvalidReferenceError(
            f"waypoints of shape {w.shape} are not allowed: an (N, 2) array of X, Y or an "
            "(N, 3) array of X, Y, Z (m) is needed")
    bad_rows = np.flatnonzero(~np.all(np.isfinite(w), axis=1))
    if bad_rows.size:
        raise InvalidReferenceError(
            f"waypoints rows {bad_rows[:5].tolist()} contain NaN or inf: all must be finite")
    step = np.hypot(*np.diff(w[:, :2], axis=0).T)
    w = w[np.concatenate(([True], step > DUPLICATE_TOLERANCE_M))]
    if len(w) < 2:
        raise InvalidReferenceError(
            "waypoints are not allowed: they have fewer than two distinct horizontal positions "
            "(zero total length); at least two distinct points are needed")
    return w


def _end_tangent(p: np.ndarray, u: np.ndarray) -> np.ndarray:
    """dP/du at u[0] of the parabola through three points (non-uniform 3-point difference),
    scaled to unit horizontal speed (u is chord length)."""
    h1, h2 = u[1] - u[0], u[2] - u[1]
    d = (-(2 * h1 + h2) / (h1 * (h1 + h2)) * p[0] + (h1 + h2) / (h1 * h2) * p[1]
         - h1 / (h2 * (h1 + h2)) * p[2])
    norm = float(np.hypot(d[0], d[1]))
    return d / norm if norm > 0 else d


def _fit_curve(pts: np.ndarray, smoothing: float) -> tuple[Callable[..., np.ndarray], float]:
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


def _even_arc_parameter(curve: Callable[..., np.ndarray], u_end: float, spacing: float
                        ) -> np.ndarray:
    """Curve parameters of points evenly spaced (<= spacing) in horizontal arc length."""
    n_fine = max(16, _ARC_OVERSAMPLE * math.ceil(u_end / spacing)) + 1
    u_fine = np.linspace(0.0, u_end, n_fine)
    xy = curve(u_fine)[:, :2]
    s_fine = np.concatenate(([0.0], np.cumsum(np.hypot(*np.diff(xy, axis=0).T))))
    n = max(3, math.ceil(s_fine[-1] / spacing) + 1)  # Eq. 6 needs at least 3 points
    return np.interp(np.linspace(0.0, s_fine[-1], n), s_fine, u_fine)


def _speed_profile(s: np.ndarray, kappa: np.ndarray, v_d: float, a_lat: float | None,
                   a_long: float | None) -> np.ndarray:
    """Speed v(s): capped by the lateral-acceleration limit, then rate-limited (see module)."""
    v = np.full_like(s, v_d)
    if a_lat is not None:
        v = np.minimum(v, np.sqrt(a_lat / np.maximum(np.abs(kappa), 1e-12)))
    if a_long is None:
        return v
    v2 = v * v
    two_a_s = 2.0 * a_long * s
    # v_i^2 <= min_j (v_j^2 + 2 a |s_i - s_j|), split into j <= i (accelerate) and j >= i (brake)
    accel = two_a_s + np.minimum.accumulate(v2 - two_a_s)
    brake = -two_a_s + np.minimum.accumulate((v2 + two_a_s)[::-1])[::-1]
    limited = np.minimum(accel, brake)
    # keep v exactly where the limit does not bind (the cumulative sums carry round-off)
    return np.where(limited < v2 * (1.0 - 1e-12), np.sqrt(limited), v)


def _terrain_preview(xy: np.ndarray, theta: np.ndarray, terrain: Terrain | None,
                     vehicle: VehicleParams | None, method: AttitudeMethod | str
                     ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Z, pitch and roll along the path (zeros without a terrain)."""
    if terrain is None:
        zeros = np.zeros(len(xy))
        return zeros, zeros, zeros
    vehicle = VehicleParams() if vehicle is None else vehicle
    z, pitch, roll = terrain.resting_pose(xy[:, 0], xy[:, 1], theta, vehicle, method)
    return np.asarray(z), np.asarray(pitch), np.asarray(roll)


# ---------------------------------------------------------------------- built-in shapes


def _sign(direction: str, name: str = "direction") -> float:
    if direction not in ("left", "right"):
        raise InvalidReferenceError(
            f"{name} = {direction!r} is not allowed: it must be 'left' or 'right'")
    return 1.0 if direction == "left" else -1.0


def _turtle(segments: list[tuple[float, float]], spacing: float) -> np.ndarray:
    """Exact points of a chain of (length_m, turn_rad) pieces from the origin heading +X.

    ``turn_rad == 0`` is a straight line of that length; otherwise an arc of that length turning
    by ``turn_rad`` (left positive), sampled analytically at spacing <= ``spacing``.
    """
    x = y = th = 0.0
    out = [np.zeros((1, 2))]
    for length, turn in segments:
        n = max(1 if turn == 0 else 2, math.ceil(length / spacing))
        d = np.linspace(0.0, length, n + 1)[1:]
        if turn == 0:
            piece = np.column_stack((x + d * math.cos(th), y + d * math.sin(th)))
        else:
            r = length / abs(turn)
            sgn = math.copysign(1.0, turn)
            cx, cy = x - sgn * r * math.sin(th), y + sgn * r * math.cos(th)
            phi = th + d * turn / length
            piece = np.column_stack((cx + sgn * r * np.sin(phi), cy - sgn * r * np.cos(phi)))
            th += turn
        out.append(piece)
        x, y = piece[-1]
    return np.vstack(out)


def _straight(spacing: float, *, length_m: float) -> np.ndarray:
    return _turtle([(_number("length_m", length_m, minimum=0.0), 0.0)], spacing)


def _arc(spacing: float, *, radius_m: float, angle_rad: float, direction: str = "left"
         ) -> np.ndarray:
    r = _number("radius_m", radius_m, minimum=0.0)
    angle = _number("angle_rad", angle_rad, minimum=0.0)
    return _turtle([(r * angle, _sign(direction) * angle)], spacing)


def _circle(spacing: float, *, radius_m: float, laps: float = 1.0, direction: str = "left"
            ) -> np.ndarray:
    angle = 2.0 * math.pi * _number("laps", laps, minimum=0.0)
    return _arc(spacing, radius_m=radius_m, angle_rad=angle, direction=direction)


def _figure_eight(spacing: float, *, radius_m: float) -> np.ndarray:
    r = _number("radius_m", radius_m, minimum=0.0)
    lap = 2.0 * math.pi
    return _turtle([(r * lap, lap), (r * lap, -lap)], spacing)


def _s_curve(spacing: float, *, amplitude_m: float, length_m: float) -> np.ndarray:
    amp = _number("amplitude_m", amplitude_m, minimum=0.0)
    length = _number("length_m", length_m, minimum=0.0)
    arc_bound = length * math.hypot(1.0, 2.0 * math.pi * amp / length)  # >= the arc length
    x = np.linspace(0.0, length, math.ceil(arc_bound / spacing) + 1)
    return np.column_stack((x, amp * np.sin(2.0 * math.pi * x / length)))


def _orchard_rows(spacing: float, *, n_rows: int, row_length_m: float, row_spacing_m: float,
                  turn_radius_m: float | None = None, first_turn: str = "left") -> np.ndarray:
    if isinstance(n_rows, bool) or not isinstance(n_rows, (int, np.integer)) or n_rows < 1:
        raise InvalidReferenceError(
            f"n_rows = {n_rows!r} is not allowed: it must be an integer >= 1")
    row = _number("row_length_m", row_length_m, minimum=0.0)
    gap = _number("row_spacing_m", row_spacing_m, minimum=0.0)
    r = 0.5 * gap if turn_radius_m is None else _number("turn_radius_m", turn_radius_m,
                                                         minimum=0.0)
    if r > 0.5 * gap * (1 + 1e-12):
        raise InvalidReferenceError(
            f"turn_radius_m = {turn_radius_m!r} is not allowed: a headland U-turn between rows "
            f"needs turn_radius_m <= row_spacing_m / 2 = {0.5 * gap:g}")
    sign = _sign(first_turn, "first_turn")
    pieces: list[tuple[float, float]] = []
    for k in range(int(n_rows)):
        pieces.append((row, 0.0))
        if k == n_rows - 1:
            break
        turn = sign * (1.0 if k % 2 == 0 else -1.0) * 0.5 * math.pi  # serpentine: alternate sides
        pieces.append((r * 0.5 * math.pi, turn))
        if gap - 2.0 * r > 1e-9:
            pieces.append((gap - 2.0 * r, 0.0))
        pieces.append((r * 0.5 * math.pi, turn))
    return _turtle(pieces, spacing)


_SHAPES: dict[ReferenceShape, Callable[..., np.ndarray]] = {
    ReferenceShape.STRAIGHT: _straight,
    ReferenceShape.ARC: _arc,
    ReferenceShape.S_CURVE: _s_curve,
    ReferenceShape.FIGURE_EIGHT: _figure_eight,
    ReferenceShape.CIRCLE: _circle,
    ReferenceShape.ORCHARD_ROWS: _orchard_rows,
}


def shape_waypoints(shape: ReferenceShape | str, *, point_spacing_m: float = 0.05,
                    origin_m: tuple[float, float] = (0.0, 0.0), heading_rad: float = 0.0,
                    **shape_params: Any) -> np.ndarray:
    """Exact points of a built-in shape, starting at ``origin_m`` heading ``heading_rad``.

    Shapes and parameters (lengths in m, angles in rad; all start at the origin heading +X
    before the rigid transform):

    * ``straight``: ``length_m``.
    * ``arc``: ``radius_m``, ``angle_rad`` (> 0), ``direction`` ``'left'`` | ``'right'``.
    * ``circle``: ``radius_m``, ``laps`` (default 1), ``direction``.
    * ``figure_eight``: ``radius_m``: a left circle followed by a right circle, tangent at the
      start.
    * ``s_curve``: ``amplitude_m``, ``length_m``: ``y = A sin(2 pi x / length)``, one period.
    * ``orchard_rows``: ``n_rows``, ``row_length_m``, ``row_spacing_m``, ``turn_radius_m``
      (default ``row_spacing_m / 2``, must not exceed it; smaller radii add a straight headland
      leg), ``first_turn`` (``'left'``: rows are stacked to the left of the first).  A
      boustrophedon serpentine: straight rows joined by headland U-turns of alternating sense.

    Returns
    -------
    ndarray, shape (N, 2)
        Points (m) spaced at most ``point_spacing_m`` (arcs sampled analytically).
    """
    try:
        kind = ReferenceShape(shape)
    except ValueError:
        allowed = ", ".join(s.value for s in ReferenceShape)
        raise InvalidReferenceError(
            f"shape = {shape!r} is not allowed: choose one of {allowed}") from None
    builder = _SHAPES[kind]
    _check_shape_params(kind, builder, shape_params)
    spacing = _number("point_spacing_m", point_spacing_m, minimum=0.0)
    pts = builder(spacing, **shape_params)
    ox, oy = (_number("origin_m", v) for v in _origin(origin_m))
    h = _number("heading_rad", heading_rad)
    rot = np.array([[math.cos(h), -math.sin(h)], [math.sin(h), math.cos(h)]])
    return pts @ rot.T + [ox, oy]


def _origin(origin_m: Any) -> tuple[Any, Any]:
    try:
        ox, oy = origin_m
    except (TypeError, ValueError):
        raise InvalidReferenceError(
            f"origin_m = {origin_m!r} is not allowed: it must be two numbers (x, y) in m") from None
    return ox, oy


def _check_shape_params(kind: ReferenceShape, builder: Callable[..., Any],
                        params: dict[str, Any]) -> None:
    sig = inspect.signature(builder).parameters
    names = [n for n, p in sig.items() if p.kind is inspect.Parameter.KEYWORD_ONLY]
    required = [n for n in names if sig[n].default is inspect.Parameter.empty]
    unknown = sorted(set(params) - set(names))
    missing = [n for n in required if n not in params]
    if unknown or missing:
        what = f"unknown parameter(s) {unknown}" if unknown else f"missing parameter(s) {missing}"
        raise InvalidReferenceError(
            f"shape {kind.value!r}: {what}; it takes {names} (required: {required})")


def reference_from_shape(shape: ReferenceShape | str, speed_mps: float, *,
                         origin_m: tuple[float, float] = (0.0, 0.0), heading_rad: float = 0.0,
                         terrain: Terrain | None = None, vehicle: VehicleParams | None = None,
                         sample_spacing_m: float = 0.05,
                         max_lateral_accel_mps2: float | None = None,
                         max_longitudinal_accel_mps2: float | None =
                         DEFAULT_MAX_LONGITUDINAL_ACCEL_MPS2,
                         start_time_s: float = 0.0,
                         attitude_method: AttitudeMethod | str = AttitudeMethod.PATCH_PLANE,
                         **shape_params: Any) -> Reference:
    """A :class:`Reference` along a built-in shape (:func:`shape_waypoints`).

    The shape's exact points (spaced ``sample_spacing_m``) go through
    :meth:`Reference.from_waypoints` with the remaining arguments, without smoothing.
    """
    pts = shape_waypoints(shape, point_spacing_m=sample_spacing_m, origin_m=origin_m,
                          heading_rad=heading_rad, **shape_params)
    return Reference.from_waypoints(
        pts, speed_mps, sample_spacing_m=sample_spacing_m, terrain=terrain, vehicle=vehicle,
        max_lateral_accel_mps2=max_lateral_accel_mps2,
        max_longitudinal_accel_mps2=max_longitudinal_accel_mps2, start_time_s=start_time_s,
        attitude_method=attitude_method)
