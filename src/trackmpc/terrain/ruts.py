"""Rut grooves along rows: pairs of grooves one track gauge apart, of varying depth.

Orchard alleys are driven along the same lines season after season, so earlier passes leave two
shallow grooves one track gauge apart (paper Sec. 2.4.2).  Each centreline (a polyline
``p_0 -> p_1 -> ...``, the path of the centre of the vehicle that made them) carries two grooves at
lateral offsets ``+-gauge_m / 2``.  With ``s`` the distance along the centreline from ``p_0`` and
``d`` the lateral distance from a groove's axis (segment by segment; at an inner joint each
segment's band reaches ``width_m`` past its end, so the bands of a bend overlap), a groove lowers
the ground by (m)::

    dz = -D(s) cos^2(pi d / w)          for |d| < w / 2 along the centreline, else 0
    D(s) = depth_m max(0, 1 + depth_variation g(s)) taper(s)

with ``w = width_m``, ``g`` a seeded unit-variance Gaussian process along each groove with
squared-exponential correlation (``correlation_length_m``; the left and right grooves differ,
which rolls the vehicle) and ``taper`` a cosine ramp from 0 to 1 over ``taper_m`` at both ends.
Where grooves overlap the deepest one counts; slopes are analytic.  With ``resolution_m``
(default 2 cm) the relief is sampled on a grid over the grooves' bounding box and bilinearly
interpolated (:class:`~trackmpc.terrain.GridTerrain`, zero outside; error at most ``h^2/8``
times the relief's curvature); ``resolution_m = None`` evaluates the grooves exactly.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from trackmpc._validate import FINITE, Integer, Maybe, Real, Validated, Vector, param
from trackmpc.errors import InvalidTerrainError
from trackmpc.model.vehicle import VehicleParams
from trackmpc.terrain.base import Terrain, as_result, nan_safe
from trackmpc.terrain.footprint import AttitudeMethod
from trackmpc.terrain.grid import GridTerrain

__all__ = ["RutTerrain"]

#: Spacing of the depth process's samples, as a fraction of its correlation length.
_DEPTH_SAMPLES_PER_CORRELATION = 8


_POINT = Vector(FINITE, 2)
_POLYLINE = Vector(_POINT, min_length=2)


@dataclass(frozen=True, kw_only=True, eq=False)
class RutTerrain(Terrain, Validated):
    """Pairs of rut grooves along straight centrelines (module docstring).

    Parameters
    ----------
    lines : sequence of polylines ((x0, y0), (x1, y1), ...)
        Centrelines of the vehicle that made the ruts (m): at least one, each of >= 2 points,
        consecutive points distinct.
    depth_m : float
        Mean groove depth D (m), >= 0; "shallow ruts" are a few centimetres.
    width_m : float
        Width w of a groove at the surface (m), > 0 (about twice a 0.15 m track).
    gauge_m : float
        Distance between the two grooves of a line (m), > 0: the track gauge of the vehicle
        that made them (Table 1: 0.68 m).
    depth_variation : float
        Relative standard deviation of the depth along a groove, in [0, 2].
    correlation_length_m : float
        Correlation length of the depth variation (m), > 0.
    taper_m : float
        Length of the ramp at each end of a groove (m), >= 0.
    seed : int
        Seed of the depth processes, >= 0.
    resolution_m : float or None
        Spacing of the raster (m), > 0, or None for the exact relief (module docstring).
    """

    _error = InvalidTerrainError

    lines: tuple[tuple[tuple[float, float], ...], ...] = param(
        constraint=Vector(_POLYLINE, min_length=1)
    )
    depth_m: float = param(0.03, Real(0.0))
    width_m: float = param(0.3, Real(0.0, low_open=True))
    gauge_m: float = param(0.68, Real(0.0, low_open=True))  # Table 1: B = 680 mm
    depth_variation: float = param(0.3, Real(0.0, 2.0))
    correlation_length_m: float = param(2.0, Real(0.0, low_open=True))
    taper_m: float = param(0.5, Real(0.0))
    seed: int = param(0, Integer(0))
    resolution_m: float | None = param(0.02, Maybe(Real(0.0, low_open=True), "exact"))
    _grooves: dict[str, Any] = field(init=False, repr=False)
    _raster: GridTerrain | None = field(init=False, repr=False)

    def __post_init__(self) -> None:
        super().__post_init__()
        rng = np.random.default_rng(self.seed)
        step = self.correlation_length_m / _DEPTH_SAMPLES_PER_CORRELATION
        grooves: list[tuple[np.ndarray, np.ndarray, float, float, int, float, float]] = []
        profiles: list[np.ndarray] = []
        for k, line in enumerate(self.lines):
            points = np.asarray(line, dtype=float)
            seg = np.diff(points, axis=0)
            lengths = np.hypot(seg[:, 0], seg[:, 1])
            if np.any(lengths <= 0.0):
                self._reject(
                    "lines", f"polylines whose consecutive points differ (line {k} repeats a point)"
                )
            arc = np.concatenate(([0.0], np.cumsum(lengths)))
            last = len(lengths) - 1
            for side in (0.5, -0.5):
                profiles.append(self._depth_profile(rng, float(arc[-1]), step))
                for j, length in enumerate(lengths):
                    t = seg[j] / length
                    normal = np.array([-t[1], t[0]])
                    # band along the segment: [lo, hi), overlapping its neighbours at joints
                    lo = -self.width_m if j > 0 else 0.0
                    hi = length + self.width_m if j < last else float(np.nextafter(length, np.inf))
                    grooves.append(
                        (
                            points[j] + side * self.gauge_m * normal,
                            t,
                            float(length),
                            float(arc[j]),
                            len(profiles) - 1,
                            lo,
                            hi,
                        )
                    )
        starts = np.array([g[0] for g in grooves])
        tangents = np.array([g[1] for g in grooves])
        lo_hi = np.array([(g[5], g[6]) for g in grooves])
        ends = starts[:, None, :] + lo_hi[:, :, None] * tangents[:, None, :]  # (G, 2, 2)
        sizes = np.array([p.size for p in profiles])
        first = np.concatenate(([0], np.cumsum(sizes)[:-1]))
        which = np.array([g[4] for g in grooves])
        object.__setattr__(
            self,
            "_grooves",
            {
                "tx": tangents[:, 0:1],
                "ty": tangents[:, 1:2],
                # s = t . (p - a), d = n . (p - a), n = (-t_y, t_x): offsets t . a and n . a
                "s0": np.sum(tangents * starts, axis=1)[:, None],
                "d0": (tangents[:, 0] * starts[:, 1] - tangents[:, 1] * starts[:, 0])[:, None],
                "lo": np.array([g[5] for g in grooves])[:, None],
                "hi": np.array([g[6] for g in grooves])[:, None],
                "arc0": np.array([g[3] for g in grooves]),
                "step": step,
                # bounding boxes of the bands (centre lines; widened by the caller's reach)
                "box_lo": ends.min(axis=1) - 0.5 * self.width_m,
                "box_hi": ends.max(axis=1) + 0.5 * self.width_m,
                # every profile's samples in one array: groove g's start at first[which[g]]
                "first": first[which],
                "last": sizes[which] - 1,
                "depth": np.concatenate(profiles),
            },
        )
        object.__setattr__(
            self,
            "_raster",
            None if self.resolution_m is None else self._rasterise(self.resolution_m),
        )

    def _rasterise(self, h: float) -> GridTerrain:
        """The relief on a grid of spacing ``h`` over the grooves' bounding box (a margin of
        zeros around it), each groove evaluated on the nodes of its own bounding box."""
        gr = self._grooves
        lo = gr["box_lo"].min(axis=0) - 2.0 * h
        hi = gr["box_hi"].max(axis=0) + 2.0 * h
        nx, ny = (int(math.ceil(v)) + 1 for v in (hi - lo) / h)
        heights = np.zeros((ny, nx))
        for g in range(len(gr["arc0"])):
            (j0, i0), (j1, i1) = (
                np.floor((gr["box_lo"][g] - lo) / h).astype(int),
                np.ceil((gr["box_hi"][g] - lo) / h).astype(int) + 1,
            )
            gx, gy = np.meshgrid(lo[0] + h * np.arange(j0, j1), lo[1] + h * np.arange(i0, i1))
            x, y = gx.ravel(), gy.ravel()
            tx, ty = gr["tx"][g : g + 1], gr["ty"][g : g + 1]
            dz = self._grooved(
                tx * x + ty * y - gr["s0"][g : g + 1],
                tx * y - ty * x - gr["d0"][g : g + 1],
                False,
                np.array([g]),
            )[0]
            block = heights[i0:i1, j0:j1]
            np.minimum(block, dz.reshape(block.shape), out=block)
        return GridTerrain(heights, (float(lo[0]), float(lo[1])), h)

    def _depth_profile(self, rng: np.random.Generator, length: float, step: float) -> np.ndarray:
        """Depth D at samples ``0, step, ...`` covering ``[0, length]``."""
        n = math.ceil(length / step) + 1
        s = np.arange(n) * step
        pad = 4 * _DEPTH_SAMPLES_PER_CORRELATION  # margin so the filter does not wrap
        white = rng.standard_normal(n + 2 * pad)
        lag = np.arange(-pad, pad + 1) * step
        # A squared-exponential correlation exp(-r^2 / (2 l^2)) is white noise filtered with
        # the Gaussian kernel exp(-r^2 / l^2).
        kernel = np.exp(-((lag / self.correlation_length_m) ** 2))
        g = np.convolve(white, kernel / math.sqrt(np.sum(kernel**2)), mode="valid")[:n]
        relative = np.maximum(0.0, 1.0 + self.depth_variation * g)
        depth = self.depth_m * relative * self._taper(s, length)
        return depth

    def _taper(self, s: np.ndarray, length: float) -> np.ndarray:
        if self.taper_m <= 0.0:
            return np.ones_like(s)
        end = np.minimum(s, length - s)
        ramp = np.clip(end / self.taper_m, 0.0, 1.0)
        return 0.5 - 0.5 * np.cos(math.pi * ramp)

    # -- evaluation -------------------------------------------------------------------------
    def _evaluate(
        self, x: np.ndarray, y: np.ndarray, slopes: bool
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Height change and (if ``slopes``; else the height again) its X, Y slopes at flat
        finite points (K,)."""
        gr = self._grooves
        tx, ty = gr["tx"], gr["ty"]
        return self._grooved(tx * x + ty * y - gr["s0"], tx * y - ty * x - gr["d0"], slopes)

    def _grooved(
        self, s: np.ndarray, d: np.ndarray, slopes: bool, grooves: np.ndarray | None = None
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Height change (and X, Y slopes) of K points from their along / across coordinates
        ``s``, ``d`` (G, K) relative to every groove (or to the ``grooves`` listed), the depth
        linearly interpolated between its samples (slopes: of that interpolant); a point inside
        several bands takes the deepest.  Evaluated on the whole (G, K) block and masked, which
        for the few grooves near a footprint is cheaper than gathering the hits."""
        gr = self._grooves
        sel = slice(None) if grooves is None else grooves
        inside = (np.abs(d) < 0.5 * self.width_m) & (s >= gr["lo"][sel]) & (s < gr["hi"][sel])
        last = gr["last"][sel][:, None]
        pos = np.clip((gr["arc0"][sel][:, None] + s) / gr["step"], 0.0, last)
        i0 = np.minimum(pos.astype(np.int64), last - 1)
        frac = pos - i0
        i0 += gr["first"][sel][:, None]
        d0, d1 = gr["depth"][i0], gr["depth"][i0 + 1]
        depth_at = d0 + (d1 - d0) * frac
        arg = (math.pi / self.width_m) * d
        cos2 = np.cos(arg)
        cos2 *= cos2
        value = np.where(inside, -depth_at * cos2, 0.0)
        if value.shape[0] == 1:
            dz = value[0]
        else:
            deepest = np.argmin(value, axis=0)
            dz = np.take_along_axis(value, deepest[None], axis=0)[0]
        if not slopes:
            return dz, dz, dz
        if value.shape[0] == 0:
            return dz, dz, dz
        pick = (np.argmin(value, axis=0)[None],)
        cols = np.arange(value.shape[1])[None]
        along = (-(d1 - d0) / gr["step"] * cos2)[pick[0], cols][0]
        across = (depth_at * (math.pi / self.width_m) * np.sin(2.0 * arg))[pick[0], cols][0]
        hit = inside[pick[0], cols][0]
        t_x = gr["tx"][sel][:, 0][pick[0][0]]
        t_y = gr["ty"][sel][:, 0][pick[0][0]]
        gx = np.where(hit, along * t_x - across * t_y, 0.0)
        gy = np.where(hit, along * t_y + across * t_x, 0.0)
        return dz, gx, gy

    def _points(self, x: Any, y: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray, tuple]:
        x, y = np.broadcast_arrays(np.asarray(x, dtype=float), np.asarray(y, dtype=float))
        shape = x.shape
        xf, bad_x = nan_safe(x.ravel())
        yf, bad_y = nan_safe(y.ravel())
        return xf, yf, bad_x | bad_y, shape

    def height(self, x: Any, y: Any) -> np.ndarray:
        if self._raster is not None:
            return self._raster.height(x, y)
        xf, yf, bad, shape = self._points(x, y)
        dz = self._evaluate(xf, yf, False)[0]
        return as_result(np.where(bad, np.nan, dz).reshape(shape))

    def gradient(self, x: Any, y: Any) -> tuple[np.ndarray, np.ndarray]:
        if self._raster is not None:
            return self._raster.gradient(x, y)
        xf, yf, bad, shape = self._points(x, y)
        _, gx, gy = self._evaluate(xf, yf, True)
        return (
            as_result(np.where(bad, np.nan, gx).reshape(shape)),
            as_result(np.where(bad, np.nan, gy).reshape(shape)),
        )

    def _footprint_heights(self, xy: np.ndarray) -> np.ndarray:
        if self._raster is not None:
            return self._raster._footprint_heights(xy)
        return self._evaluate(xy[0], xy[1], False)[0]

    def _build_kernel(self, rot: np.ndarray, op: np.ndarray, k: int) -> dict[str, Any]:
        """The footprint rotation folded into the groove coordinates: ``(s, d) = W @ (x, y,
        cos, sin) - offsets`` with W (G, 2, K, 4), and the footprint's reach from its centre
        (for the bounding-box test)."""
        gr = self._grooves
        rx, ry = rot[:k], rot[k:]
        tx, ty = gr["tx"][:, :, None], gr["ty"][:, :, None]
        w = np.stack((tx * rx + ty * ry, tx * ry - ty * rx), axis=1)  # (G, 2, K, 4)
        offsets = np.stack(
            (np.repeat(gr["s0"], k, axis=1), np.repeat(gr["d0"], k, axis=1)), axis=1
        )  # (G, 2, K)
        reach = float(np.max(np.hypot(rot[:k, 2], rot[:k, 3])))
        return {
            "w": w,
            "offsets": offsets,
            "op": op,
            "k": k,
            "box_lo": gr["box_lo"] - reach,
            "box_hi": gr["box_hi"] + reach,
        }

    def _plane_scalar(
        self, x: float, y: float, theta: float, vehicle: VehicleParams, method: AttitudeMethod
    ) -> tuple[float, float, float]:
        if self._raster is not None:
            return self._raster._plane_scalar(x, y, theta, vehicle, method)
        kern = self._kernel(vehicle, method)
        near = np.nonzero(
            (kern["box_lo"][:, 0] <= x)
            & (x <= kern["box_hi"][:, 0])
            & (kern["box_lo"][:, 1] <= y)
            & (y <= kern["box_hi"][:, 1])
        )[0]
        if near.size == 0:
            return 0.0, 0.0, 0.0
        sd = (
            kern["w"][near] @ np.array((x, y, math.cos(theta), math.sin(theta)))
            - kern["offsets"][near]
        )  # (g, 2, K)
        dz = self._grooved(sd[:, 0], sd[:, 1], False, near)[0]
        return (kern["op"] @ dz).tolist()
