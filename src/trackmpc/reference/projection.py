"""Closest point on a sampled path: the projection behind :meth:`Reference.project`.

The path is the polyline through its samples; a query point is projected on every candidate
segment (the fraction along it clamped to [0, 1]) and the nearest projection wins (the first on a
tie).  Candidates are the segments overlapping ``[hint - window, hint + window]`` in arc length
when a hint is given, otherwise the segments next to the nearest samples (a KD-tree look-up).
One point with a hint works on slices of the segments in the window; many points are processed
in cache-sized chunks.
"""

from __future__ import annotations

import math
from bisect import bisect_left, bisect_right
from typing import Any

import numpy as np
from scipy.spatial import cKDTree

from trackmpc._validate import Real, check, reject
from trackmpc.errors import InvalidReferenceError

__all__ = ["DEFAULT_PROJECT_WINDOW_M", "PathProjector"]

#: Half-width of the local search of :meth:`Reference.project` when only a hint is given (m).
DEFAULT_PROJECT_WINDOW_M = 5.0
#: Nearest path points examined per query by the global search.
_PROJECT_NEIGHBOURS = 8
#: Query points per chunk of a vectorised windowed projection (cache-sized).
_PROJECT_CHUNK = 256
#: Python types taken by the scalar fast paths (np.float64 is a float subclass, bool an int one).
_REAL = (float, int)
_WINDOW = Real(0.0, low_open=True)


class PathProjector:
    """Projection of world points onto the polyline through ``points`` (M, 2) (m), whose
    arc lengths are ``s_m`` (M,) (m, strictly increasing); :meth:`project` is
    :meth:`Reference.project <trackmpc.reference.Reference.project>`."""

    def __init__(self, points: np.ndarray, s_m: np.ndarray) -> None:
        self._points = points
        self._s = s_m
        self._n = len(s_m)
        interior = np.ascontiguousarray(s_m[1:-1])  # searchsorted on it gives segment indices
        self._interior = interior
        self._interior_list = interior.tolist()  # bisect on it is the scalar searchsorted
        px, py = np.ascontiguousarray(points[:, 0]), np.ascontiguousarray(points[:, 1])
        dx, dy = np.diff(px), np.diff(py)
        self._segments = (px[:-1], py[:-1], dx, dy, 1.0 / (dx * dx + dy * dy), np.hypot(dx, dy))
        self._tree: cKDTree | None = None

    def project(
        self, x: Any, y: Any, s_hint_m: Any = None, window_m: float | None = None
    ) -> tuple[Any, Any, Any]:
        """:meth:`Reference.project <trackmpc.reference.Reference.project>` (its docstring
        gives the parameters and results)."""
        if s_hint_m is not None:
            if window_m is None:
                window = DEFAULT_PROJECT_WINDOW_M
            elif type(window_m) is float and 0.0 < window_m < math.inf:
                window = window_m  # what the check accepts, without its cost (every step)
            else:
                window = check(
                    "Reference.project", "window_m", window_m, _WINDOW, InvalidReferenceError
                )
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
                reject(
                    "Reference.project",
                    "window_m",
                    window_m,
                    "None without s_hint_m (give "
                    "a hint, or leave window_m as None for a global search)",
                    InvalidReferenceError,
                )
            segments = self._global_candidates(px, py)
            s, cross, index = self._closest(px, py, segments)
        else:
            s, cross, index = self._closest_in_windows(px, py, hint, window)
        out = (s.reshape(shape), cross.reshape(shape), index.reshape(shape))
        if not shape:
            return float(out[0]), float(out[1]), int(out[2])
        return out

    def _project_window_scalar(
        self, px: float, py: float, hint: float, window: float
    ) -> tuple[float, float, int] | None:
        """:meth:`project` of one finite point with a hint: the candidate segments of
        :meth:`_window_candidates` are one contiguous range, so they are slices (no gathers) and
        the arithmetic of :meth:`_closest` runs on them as is (same result, same tie-break).
        None when the window holds no segment (left to the general path)."""
        interior = self._interior_list
        lo = bisect_right(interior, hint - window)
        hi = bisect_left(interior, hint + window)
        if hi < lo:
            return None
        seg = slice(lo, hi + 1)
        best, frac, cross = self._closest_one(px, py, *(a[seg] for a in self._segments[:5]))
        j = lo + best
        length = self._segments[5][j]
        return float(self._s[j] + frac * length), float(cross / length), j

    def _project_global_scalar(self, px: float, py: float) -> tuple[float, float, int]:
        """:meth:`project` of one finite point without a hint: the candidates of
        :meth:`_global_candidates` for one point, then the arithmetic of :meth:`_closest`."""
        if self._tree is None:
            self._tree = cKDTree(self._points)
        near = np.asarray(self._tree.query((px, py), k=min(_PROJECT_NEIGHBOURS, self._n))[1])
        near = near.reshape(-1)
        seg = np.concatenate((near - 1, near))
        seg = np.minimum(np.maximum(seg, 0, out=seg), self._n - 2, out=seg)  # np.clip, faster
        best, frac, cross = self._closest_one(px, py, *(a.take(seg) for a in self._segments[:5]))
        j = int(seg[best])
        length = self._segments[5][j]
        return float(self._s[j] + frac * length), float(cross / length), j

    @staticmethod
    def _closest_one(
        px: float,
        py: float,
        x0: np.ndarray,
        y0: np.ndarray,
        sx: np.ndarray,
        sy: np.ndarray,
        inv_len2: np.ndarray,
    ) -> tuple[int, Any, Any]:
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
            self._tree = cKDTree(self._points)
        k = min(_PROJECT_NEIGHBOURS, self._n)
        _, near = self._tree.query(np.column_stack((px[:, 0], py[:, 0])), k=k)
        near = np.asarray(near).reshape(len(px), k)
        return np.clip(np.concatenate((near - 1, near), axis=1), 0, self._n - 2)

    def _closest_in_windows(
        self, px: np.ndarray, py: np.ndarray, hint: np.ndarray, window: float
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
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
        parts = [
            self._closest(
                px[i : i + step],
                py[i : i + step],
                self._window_candidates(hint[i : i + step], window),
            )
            for i in range(0, n, step)
        ]
        return tuple(np.concatenate(p) for p in zip(*parts))  # type: ignore[return-value]

    def _window_candidates(self, hint: np.ndarray, window: float) -> np.ndarray:
        """All segments overlapping ``[hint - window, hint + window]``, shape (P, C)."""
        interior = self._interior  # searchsorted on it gives segment indices directly
        lo = np.searchsorted(interior, hint[:, 0] - window, side="right")
        hi = np.searchsorted(interior, hint[:, 0] + window, side="left")
        span = int(np.max(hi - lo)) + 1
        return np.minimum(lo[:, None] + np.arange(span), hi[:, None])

    def _closest(
        self, px: np.ndarray, py: np.ndarray, seg: np.ndarray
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
        return self._s[j] + f * length[j], cross, j
