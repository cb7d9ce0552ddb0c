"""The :class:`Reference`: a path sampled densely in arc length, its look-ups and projection.

All samples live in one precomputed table (columns of :mod:`trackmpc.reference.sample`);
:meth:`Reference.sample` and :meth:`Reference.horizon` are a ``searchsorted`` plus one linear
interpolation of the table rows (a few microseconds; scalar queries use ``bisect`` on a list and
one table column, with the same arithmetic).  Outside ``[start_time_s, end_time_s]`` the sample
is the first / last point with speed 0 (the path has not started / has ended).
:meth:`Reference.project` is the :class:`~trackmpc.reference.projection.PathProjector` of the
path's points.
"""

from __future__ import annotations

import math
from bisect import bisect_right
from functools import partial
from typing import Any, overload

import numpy as np

from trackmpc._validate import FLAG, InstanceOf, Integer, Maybe, Real, check
from trackmpc.errors import InvalidReferenceError
from trackmpc.model.vehicle import VehicleParams
from trackmpc.reference.build import DEFAULT_MAX_LONGITUDINAL_ACCEL_MPS2, path_table
from trackmpc.reference.projection import PathProjector
from trackmpc.reference.sample import COLUMNS, N_COLS, SPEED, ReferenceSample, S, T, new_sample
from trackmpc.reference.shapes import ReferenceShape, shape_waypoints
from trackmpc.terrain import AttitudeMethod, Terrain

__all__ = ["Reference", "reference_from_shape"]

#: Distinct (n_steps, period_s) pairs whose horizon time offsets a Reference keeps.
_MAX_CACHED_HORIZONS = 16
#: Python types taken by the scalar fast paths (np.float64 is a float subclass, bool an int one).
_REAL = (float, int)
_POSITIVE = Real(0.0, low_open=True)
_LIMIT = Maybe(_POSITIVE, "no limit")
#: check(name, value, constraint) of a from_waypoints argument
_arg = partial(check, "Reference.from_waypoints", error=InvalidReferenceError)


class _Column:
    """One column of a :class:`Reference`'s sample table, read-only (a view, shape (M,))."""

    def __init__(self, name: str, doc: str) -> None:
        self._index = COLUMNS.index(name)
        self.__doc__ = doc

    @overload
    def __get__(self, obj: None, owner: type) -> _Column: ...
    @overload
    def __get__(self, obj: Reference, owner: type) -> np.ndarray: ...
    def __get__(self, obj: Reference | None, owner: type) -> _Column | np.ndarray:
        if obj is None:
            return self
        return obj._table[:, self._index]

    def __set__(self, obj: Reference, value: Any) -> None:
        raise AttributeError("a Reference's columns are read-only")


class Reference:
    """A planar path sampled densely in arc length, with time, speed and terrain preview.

    Build it with :meth:`from_waypoints` or :meth:`from_shape`; the constructor takes the sample
    table directly (each argument an array of shape (M,), M >= 2, ``t_s`` and ``s_m`` strictly
    increasing) and is meant for tools that already have one.
    """

    def __init__(
        self,
        *,
        t_s: Any,
        s_m: Any,
        x_m: Any,
        y_m: Any,
        theta_rad: Any,
        curvature_per_m: Any,
        speed_mps: Any,
        z_m: Any = None,
        pitch_rad: Any = None,
        roll_rad: Any = None,
    ) -> None:
        given = {
            "t_s": t_s,
            "s_m": s_m,
            "x_m": x_m,
            "y_m": y_m,
            "z_m": z_m,
            "theta_rad": theta_rad,
            "curvature_per_m": curvature_per_m,
            "speed_mps": speed_mps,
            "pitch_rad": pitch_rad,
            "roll_rad": roll_rad,
        }
        n = np.size(t_s)
        cols = [self._column(name, given[name], n) for name in COLUMNS]
        table = np.column_stack(cols)
        for k in (T, S):
            if not np.all(np.diff(table[:, k]) > 0):
                raise InvalidReferenceError(
                    f"Reference.{COLUMNS[k]} is not allowed: it must be strictly increasing"
                )
        table.setflags(write=False)
        self._table = table
        self._lookup = {key: self._lookup_table(table, key) for key in (T, S)}
        # the interior key values as Python lists: bisect on them is the scalar searchsorted
        self._interior = {key: self._lookup[key][2].tolist() for key in (T, S)}
        self._projector = PathProjector(table[:, 2:4], table[:, S])
        self._steps: dict[int, np.ndarray] = {}
        self._offsets: dict[tuple[int, float], np.ndarray] = {}

    @staticmethod
    def _column(name: str, value: Any, n: int) -> np.ndarray:
        if value is None and name in ("z_m", "pitch_rad", "roll_rad"):
            return np.zeros(n)
        col = np.asarray(value, dtype=float)
        if col.shape != (n,) or n < 2 or not np.all(np.isfinite(col)):
            raise InvalidReferenceError(
                f"Reference.{name} of shape {col.shape} is not allowed: it must be {n} >= 2 "
                "finite values, one per sample"
            )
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
    def from_waypoints(
        cls,
        waypoints: Any,
        speed_mps: float,
        *,
        smoothing: float = 0.0,
        sample_spacing_m: float = 0.05,
        terrain: Terrain | None = None,
        vehicle: VehicleParams | None = None,
        max_lateral_accel_mps2: float | None = None,
        max_longitudinal_accel_mps2: float | None = DEFAULT_MAX_LONGITUDINAL_ACCEL_MPS2,
        start_time_s: float = 0.0,
        attitude_method: AttitudeMethod | str = AttitudeMethod.PATCH_PLANE,
        start_at_rest: bool = True,
        stop_at_rest: bool = True,
    ) -> Reference:
        """Fit, resample and time-parameterise a path through waypoints.

        The steps are those of :mod:`trackmpc.reference.build`.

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
            Limit on |dv/dt| used to smooth the speed profile and to ramp it from and to rest
            (m/s^2), > 0; None disables it (and the ramps).  The default is half the rate Table
            2's increment limit allows (:mod:`trackmpc.reference.build`).
        start_at_rest, stop_at_rest : bool
            The speed profile starts from 0 at the first point / comes to 0 at the last one,
            limited by ``max_longitudinal_accel_mps2`` (a vehicle standing at the start cannot
            follow a reference that starts at full speed).
        start_time_s : float
            Time of the first sample (s).
        attitude_method : AttitudeMethod or str
            Footprint plane fit used for the terrain preview.

        Raises
        ------
        InvalidReferenceError
            For bad waypoints or parameters; the message names the argument and what is allowed.
        """
        speed = _arg("speed_mps", speed_mps, _POSITIVE)
        spacing = _arg("sample_spacing_m", sample_spacing_m, _POSITIVE)
        smooth = _arg("smoothing", smoothing, Real(0.0))
        a_lat = _arg("max_lateral_accel_mps2", max_lateral_accel_mps2, _LIMIT)
        a_long = _arg("max_longitudinal_accel_mps2", max_longitudinal_accel_mps2, _LIMIT)
        t0 = _arg("start_time_s", start_time_s, Real())
        _arg("terrain", terrain, Maybe(InstanceOf(Terrain), "flat ground"))
        start = _arg("start_at_rest", start_at_rest, FLAG)
        stop = _arg("stop_at_rest", stop_at_rest, FLAG)
        return cls(
            **path_table(
                waypoints,
                speed,
                smooth,
                spacing,
                terrain,
                vehicle,
                a_lat,
                a_long,
                t0,
                attitude_method,
                start,
                stop,
            )
        )

    @classmethod
    def from_shape(cls, shape: ReferenceShape | str, speed_mps: float, **kwargs: Any) -> Reference:
        """Same as :func:`reference_from_shape`."""
        return reference_from_shape(shape, speed_mps, **kwargs)

    # ------------------------------------------------------------------ properties

    t_s = _Column("t_s", "Time of each sample (s), shape (M,).")
    s_m = _Column("s_m", "Arc length of each sample (m), shape (M,).")
    z_m = _Column("z_m", "Height of each sample (m), shape (M,).")
    theta_rad = _Column("theta_rad", "Unwrapped heading of each sample (rad), shape (M,).")
    curvature_per_m = _Column(
        "curvature_per_m", "Curvature of each sample (1/m, left positive), shape (M,)."
    )
    speed_mps = _Column("speed_mps", "Speed profile (m/s), shape (M,).")
    pitch_rad = _Column("pitch_rad", "Terrain pitch preview (rad), shape (M,).")
    roll_rad = _Column("roll_rad", "Terrain roll preview (rad), shape (M,).")

    @property
    def points(self) -> np.ndarray:
        """Horizontal path points (m), shape (M, 2)."""
        return self._table[:, 2:4]

    @property
    def length_m(self) -> float:
        """Total horizontal arc length (m)."""
        return float(self._table[-1, S])

    @property
    def start_time_s(self) -> float:
        """Time of the first sample (s)."""
        return float(self._table[0, T])

    @property
    def end_time_s(self) -> float:
        """Time of the last sample (s)."""
        return float(self._table[-1, T])

    @property
    def duration_s(self) -> float:
        """Time to drive the whole path (s)."""
        return self.end_time_s - self.start_time_s

    def __len__(self) -> int:
        return self._table.shape[0]

    def __repr__(self) -> str:
        return (
            f"Reference(length_m={self.length_m:.3f}, duration_s={self.duration_s:.3f}, "
            f"samples={len(self)})"
        )

    # ------------------------------------------------------------------ look-ups

    def _rows(self, key: int, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Columns (10, n) linearly interpolated at ``q`` (1-D) of column ``key``, clamped to
        the ends, and the clamped query.  Kept to a handful of NumPy calls: the controller calls
        this every cycle."""
        first, last, interior, stacked = self._lookup[key]
        qc = np.minimum(np.maximum(q, first), last)
        seg = stacked.take(interior.searchsorted(qc, side="right"), axis=1)
        n_cols = len(COLUMNS)
        return seg[:n_cols] + (qc - seg[key]) * seg[n_cols:], qc

    def _segment(self, key: int, q: float) -> tuple[np.ndarray, float]:
        """The table segment (20,) of one finite query of column ``key`` and the clamped query,
        with a ``bisect`` on a list for :meth:`_rows`'s ``searchsorted`` (same segment)."""
        first, last, _, stacked = self._lookup[key]
        qc = min(max(q, first), last)
        return stacked[:, bisect_right(self._interior[key], qc)], qc

    def _row(self, key: int, q: float) -> tuple[np.ndarray, float]:
        """:meth:`_rows` for one finite query: the columns (10,) and the clamped query (same
        segment, same arithmetic)."""
        seg, qc = self._segment(key, q)
        return seg[:N_COLS] + (qc - seg[key]) * seg[N_COLS:], qc

    def _pack(self, cols: np.ndarray, shape: tuple[int, ...]) -> ReferenceSample:
        if not shape:
            return new_sample(c[0] for c in cols)
        if len(shape) != 1:
            cols = cols.reshape((len(COLUMNS),) + shape)
        return new_sample(cols)

    def sample(self, t_s: Any) -> ReferenceSample:
        """Reference at time(s) ``t_s`` (s), scalar or any array shape.

        Beyond the end the last point is returned with speed 0; before the start, the first
        point with speed 0.  ``t_s`` in the sample is the query time.
        """
        if isinstance(t_s, _REAL):
            q = float(t_s)
            if math.isfinite(q):  # NaN keeps the array path's semantics
                cols, clamped = self._row(T, q)
                cols[T] = q
                if q != clamped:
                    cols[SPEED] *= 0.0  # outside the time span the reference stands still
                return new_sample(cols)  # its items are NumPy float scalars, as below
        qa = np.asarray(t_s, dtype=float)
        flat = qa.reshape(-1)
        cols, clamped_a = self._rows(T, flat)
        cols[T] = flat
        cols[SPEED] *= flat == clamped_a  # outside the time span the reference stands still
        return self._pack(cols, qa.shape)

    def arc_length_at(self, t_s: float) -> float:
        """Arc length (m) of the reference point at time ``t_s`` (s): ``float(sample(t_s).s_m)``
        without the other nine columns (the tracking-loss monitor asks every step)."""
        if isinstance(t_s, _REAL):
            q = float(t_s)
            if math.isfinite(q):
                seg, qc = self._segment(T, q)
                return float(seg[S] + (qc - seg[T]) * seg[N_COLS + S])  # _row's arithmetic
        return float(self.sample(t_s).s_m)

    def horizon(self, t0_s: float, n_steps: int, period_s: float) -> ReferenceSample:
        """Reference at ``t0_s + i * period_s`` for ``i = 0 .. n_steps`` (n_steps + 1 samples)."""
        try:  # i * period_s for a validated (n_steps, period_s) pair seen before
            offsets = self._offsets.get((n_steps, period_s))
        except TypeError:  # an unhashable period_s (e.g. an array)
            offsets = None
        if offsets is None:
            steps = self._steps.get(n_steps)
            if steps is None:
                n = check(
                    "Reference.horizon", "n_steps", n_steps, Integer(0), InvalidReferenceError
                )
                steps = self._steps.setdefault(n, np.arange(n + 1, dtype=float))
            # a one-element array is a period as well (it cannot be a cache key)
            one = (
                period_s.item()
                if isinstance(period_s, np.ndarray) and period_s.size == 1
                else period_s
            )
            check("Reference.horizon", "period_s", one, _POSITIVE, InvalidReferenceError)
            offsets = steps * period_s
            if isinstance(period_s, _REAL):
                if len(self._offsets) >= _MAX_CACHED_HORIZONS:
                    self._offsets.clear()
                offsets.setflags(write=False)
                self._offsets[(n_steps, period_s)] = offsets
        q = t0_s + offsets
        first, last, interior, stacked = self._lookup[T]
        if q.ndim == 1 and q[0] >= first and q[-1] <= last:
            # the whole horizon inside the time span (q is increasing): what sample() computes,
            # without the clamping and the speed zeroing that are identities here
            seg = stacked.take(interior.searchsorted(q, side="right"), axis=1)
            cols = seg[N_COLS:]  # in place: seg[:n] + (q - seg[key]) * seg[n:], no temporaries
            cols *= q - seg[T]
            cols += seg[:N_COLS]
            cols[T] = q
            return new_sample(cols)
        return self.sample(q)

    def sample_at_s(self, s_m: Any) -> ReferenceSample:
        """Reference at arc length(s) ``s_m`` (m), clamped to ``[0, length_m]``.

        The sample's ``t_s`` is the time the reference passes that point; speed is not zeroed.
        """
        if isinstance(s_m, _REAL) and math.isfinite(float(s_m)):
            return new_sample(self._row(S, float(s_m))[0])
        q = np.asarray(s_m, dtype=float)
        return self._pack(self._rows(S, q.reshape(-1))[0], q.shape)

    def project(
        self, x: Any, y: Any, s_hint_m: Any = None, window_m: float | None = None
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
        return self._projector.project(x, y, s_hint_m, window_m)


def reference_from_shape(
    shape: ReferenceShape | str,
    speed_mps: float,
    *,
    origin_m: tuple[float, float] = (0.0, 0.0),
    heading_rad: float = 0.0,
    terrain: Terrain | None = None,
    vehicle: VehicleParams | None = None,
    sample_spacing_m: float = 0.05,
    max_lateral_accel_mps2: float | None = None,
    max_longitudinal_accel_mps2: float | None = DEFAULT_MAX_LONGITUDINAL_ACCEL_MPS2,
    start_time_s: float = 0.0,
    attitude_method: AttitudeMethod | str = AttitudeMethod.PATCH_PLANE,
    start_at_rest: bool = True,
    stop_at_rest: bool = True,
    **shape_params: Any,
) -> Reference:
    """A :class:`Reference` along a built-in shape (:func:`shape_waypoints`).

    The shape's exact points (spaced ``sample_spacing_m``) go through
    :meth:`Reference.from_waypoints` with the remaining arguments, without smoothing.
    """
    pts = shape_waypoints(
        shape,
        point_spacing_m=sample_spacing_m,
        origin_m=origin_m,
        heading_rad=heading_rad,
        **shape_params,
    )
    return Reference.from_waypoints(
        pts,
        speed_mps,
        sample_spacing_m=sample_spacing_m,
        terrain=terrain,
        vehicle=vehicle,
        max_lateral_accel_mps2=max_lateral_accel_mps2,
        max_longitudinal_accel_mps2=max_longitudinal_accel_mps2,
        start_time_s=start_time_s,
        attitude_method=attitude_method,
        start_at_rest=start_at_rest,
        stop_at_rest=stop_at_rest,
    )
