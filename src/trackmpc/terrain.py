"""Terrain height fields and the attitude of a tracked vehicle resting on them.

Frames (DESIGN.md): world X east, Y north, Z up; body x forward, y left, z up; Z-Y-X Euler angles
yaw theta, pitch beta, roll gamma.  A terrain is a height field ``z = h(X, Y)`` (m) with gradient
``(dh/dX, dh/dY)`` (dimensionless rise over run).

Attitude under the track footprint
----------------------------------
The vehicle rests on two contact patches of length L (``contact_length_m``) and width b
(``track_width_m``) centred on the body lines y = +B/2 (left) and y = -B/2 (right)
(``track_gauge_m``).  Sample points of the footprint are placed in the heading-aligned horizontal
frame (x along the heading, y to its left) and the terrain height is read at their world
positions.  A plane ``z = a + u x + w y`` is fitted by least squares to the heights:

* ``AttitudeMethod.CORNERS``: the 8 patch corners (4 per patch);
* ``AttitudeMethod.PATCH_PLANE``: the centres of a 5 (along) x 2 (across) grid of equal cells on
  each patch, i.e. a midpoint-rule approximation of the area-weighted fit over both patches.

Because the footprint layout is the same at every pose, the fit is one fixed pseudo-inverse
applied to the sampled heights; it is vectorised over any number of poses.  A single pose given as
scalars (the plants call this every step) takes a lean path with the same fit: the rotation of the
footprint and, where the terrain allows, its height evaluation and the fit are folded into a few
small matrix products, and flat and plane terrains use the closed form below.  ``a`` is the ground
height under the vehicle centre, ``u`` the slope along the heading and ``w`` the slope to the left.

With body z along the plane normal ``n ~ (-u, -w, 1)`` and body x the heading direction projected
vertically onto the plane (so that yaw stays the heading of the body x-axis, as in Z-Y-X angles),
the rotation ``R = Rz(theta) Ry(beta) Rx(gamma)`` gives::

    body x in world = (c_th c_b, s_th c_b, -s_b)        ->  beta  = -atan(u)
    body z in world (heading frame) = (s_b c_g, -s_g, c_b c_g) = n / |n|
                                                        ->  gamma = atan2(w, sqrt(1 + u^2))

so positive pitch is nose down (driving uphill gives negative pitch) and positive roll is left side
up.  On a plane terrain ``h = h0 + s_x X + s_y Y`` the fit is exact for every method, with
``u = s_x cos(theta) + s_y sin(theta)`` and ``w = -s_x sin(theta) + s_y cos(theta)``.

Height fields
-------------
``FlatTerrain``, ``PlaneTerrain``, ``SinusoidTerrain`` (sum of plane waves), ``RandomTerrain``
(seeded, periodic Gaussian random field), ``GridTerrain`` (bilinear interpolation of a height map)
and ``CompositeTerrain`` (sum of terrains).  ``terrain_from_spec`` builds them from a scenario's
``terrain`` mapping.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, fields
from enum import Enum
from functools import lru_cache
from pathlib import Path
from typing import Any

import numpy as np
from scipy import ndimage

from trackmpc.vehicle import InvalidParameterError, VehicleParams

__all__ = [
    "AttitudeMethod",
    "CompositeTerrain",
    "FlatTerrain",
    "GridTerrain",
    "InvalidTerrainError",
    "PlaneTerrain",
    "RandomTerrain",
    "SinusoidComponent",
    "SinusoidTerrain",
    "Terrain",
    "footprint_points",
    "terrain_from_spec",
]

#: Footprint sample grid of ``AttitudeMethod.PATCH_PLANE``: cells along and across each patch.
PATCH_SAMPLES_ALONG = 5
PATCH_SAMPLES_ACROSS = 2
#: Largest random-field grid side (nodes); keeps memory below ~0.5 GB for the three fields.
MAX_RANDOM_GRID_NODES = 4096


class InvalidTerrainError(InvalidParameterError):
    """A terrain parameter or specification is outside the allowed set."""


class AttitudeMethod(str, Enum):
    """How the ground plane under the two track contact patches is fitted."""

    CORNERS = "corners"
    PATCH_PLANE = "patch_plane"


# --------------------------------------------------------------------------------------------
# validation helpers


def _finite(owner: str, name: str, value: Any) -> float:
    try:
        out = float(value)
    except (TypeError, ValueError):
        out = math.nan
    if not math.isfinite(out):
        raise InvalidTerrainError(
            f"{owner}.{name} = {value!r} is not allowed: it must be a finite number")
    return out


def _positive(owner: str, name: str, value: Any, allow_inf: bool = False) -> float:
    try:
        out = float(value)
    except (TypeError, ValueError):
        out = math.nan
    ok = out > 0 and (math.isfinite(out) or (allow_inf and out == math.inf))
    if not ok:
        allowed = "a number > 0 (inf for no variation)" if allow_inf else "a finite number > 0"
        raise InvalidTerrainError(
            f"{owner}.{name} = {value!r} is not allowed: it must be {allowed}")
    return out


def _pair(owner: str, name: str, value: Any, positive: bool) -> tuple[float, float]:
    items = (value, value) if np.ndim(value) == 0 and positive else value
    try:
        pair = tuple(float(v) for v in items)
    except (TypeError, ValueError):
        pair = ()
    kind = "> 0" if positive else "finite"
    if len(pair) != 2 or not all(math.isfinite(v) and (v > 0 or not positive) for v in pair):
        raise InvalidTerrainError(
            f"{owner}.{name} = {value!r} is not allowed: it must be two {kind} numbers (x, y) "
            f"in metres" + (" or one number for both" if positive else ""))
    return pair


#: ``_method`` look-up without the Enum call, keyed by the members and by their values.
_METHODS: dict[Any, AttitudeMethod] = {**{m: m for m in AttitudeMethod},
                                       **{m.value: m for m in AttitudeMethod}}


def _method(method: AttitudeMethod | str) -> AttitudeMethod:
    try:
        return _METHODS[method]
    except (KeyError, TypeError):
        pass
    try:
        return AttitudeMethod(method)
    except ValueError:
        allowed = ", ".join(m.value for m in AttitudeMethod)
        raise InvalidTerrainError(
            f"method = {method!r} is not allowed: choose one of {allowed}") from None


def _out(a: np.ndarray) -> np.ndarray:
    """Return arrays unchanged and 0-d results as NumPy float scalars."""
    return a[()]


# --------------------------------------------------------------------------------------------
# footprint geometry


def footprint_points(vehicle: VehicleParams,
                     method: AttitudeMethod | str = AttitudeMethod.PATCH_PLANE) -> np.ndarray:
    """Sample points of the two contact patches in the heading-aligned frame.

    Parameters
    ----------
    vehicle : VehicleParams
        Supplies L = ``contact_length_m``, b = ``track_width_m`` and B = ``track_gauge_m``.
    method : AttitudeMethod or str
        ``corners``: the 8 patch corners; ``patch_plane``: the centres of a
        ``PATCH_SAMPLES_ALONG x PATCH_SAMPLES_ACROSS`` grid of cells on each patch.

    Returns
    -------
    ndarray, shape (K, 2)
        (x forward, y left) of each sample point (m), left patch first.
    """
    geometry = (float(vehicle.contact_length_m), float(vehicle.track_gauge_m),
                float(vehicle.track_width_m))
    return _footprint(*geometry, _method(method))[0].copy()


@lru_cache(maxsize=32)
def _footprint(length_m: float, gauge_m: float, width_m: float,
               method: AttitudeMethod) -> tuple[np.ndarray, np.ndarray]:
    """Footprint points (K, 2) and the least-squares operator (3, K) giving (a, u, w)."""
    if method is AttitudeMethod.CORNERS:
        along = np.array([-0.5, 0.5]) * length_m
        across = np.array([-0.5, 0.5]) * width_m
    else:  # cell centres: the midpoint rule for the area-weighted fit
        along = ((np.arange(PATCH_SAMPLES_ALONG) + 0.5) / PATCH_SAMPLES_ALONG - 0.5) * length_m
        across = ((np.arange(PATCH_SAMPLES_ACROSS) + 0.5) / PATCH_SAMPLES_ACROSS - 0.5) * width_m
    ax, ay = np.meshgrid(along, across, indexing="ij")
    patch = np.column_stack((ax.ravel(), ay.ravel()))
    half = 0.5 * gauge_m
    points = np.vstack((patch + [0.0, half], patch - [0.0, half]))
    design = np.column_stack((np.ones(len(points)), points))
    operator = np.linalg.pinv(design)
    points.setflags(write=False)
    operator.setflags(write=False)
    return points, operator


#: Per-(vehicle, method) data of the scalar fast path; see :func:`_scalar_footprint`.
_SCALAR_FOOTPRINTS: dict[tuple[int, AttitudeMethod], tuple[Any, np.ndarray, np.ndarray, int]] = {}
_SCALAR_FOOTPRINTS_MAX = 32
#: Python types taken by the scalar fast path (np.float64 is a float subclass, bool an int one).
_REAL = (float, int)


def _scalar_footprint(vehicle: VehicleParams, method: AttitudeMethod
                      ) -> tuple[np.ndarray, np.ndarray, int]:
    """Data of the one-pose fit: ``rot`` (2K, 4), ``operator`` (3, K) and K.

    ``rot @ (x, y, cos theta, sin theta)`` stacks the world X (first K rows) and Y of the K
    footprint points of a pose, so the rotation is one small product instead of a handful of
    array operations.  Keyed by the vehicle's identity (VehicleParams is frozen; the entry keeps
    the vehicle alive, so the id cannot be reused while cached).
    """
    key = (id(vehicle), method)
    hit = _SCALAR_FOOTPRINTS.get(key)
    if hit is not None and hit[0] is vehicle:
        return hit[1], hit[2], hit[3]
    points, operator = _footprint(float(vehicle.contact_length_m), float(vehicle.track_gauge_m),
                                  float(vehicle.track_width_m), method)
    k = len(points)
    px, py = points[:, 0], points[:, 1]
    rot = np.zeros((2 * k, 4))
    rot[:k, 0], rot[:k, 2], rot[:k, 3] = 1.0, px, -py  # X = x + c px - s py
    rot[k:, 1], rot[k:, 2], rot[k:, 3] = 1.0, py, px  # Y = y + c py + s px
    rot.setflags(write=False)
    op = np.ascontiguousarray(operator)
    op.setflags(write=False)
    if len(_SCALAR_FOOTPRINTS) >= _SCALAR_FOOTPRINTS_MAX:
        _SCALAR_FOOTPRINTS.clear()
    _SCALAR_FOOTPRINTS[key] = (vehicle, rot, op, k)
    return rot, op, k


# --------------------------------------------------------------------------------------------
# base class


class Terrain(ABC):
    """A height field ``z = h(X, Y)`` (m) over the world plane, with the vehicle's attitude on it.

    Subclasses implement :meth:`height` and :meth:`gradient`; both broadcast over array inputs and
    return 0-d results (NumPy float scalars) for scalar inputs.

    Scalar poses (Python or NumPy float/int ``x``, ``y``, ``theta``, all finite) take a fast path
    (:meth:`_plane_scalar`): the simulator calls :meth:`resting_pose` once or more per plant step.
    It evaluates the same footprint fit as the vectorised path (equal to round-off); a subclass
    may speed up its footprint heights (:meth:`_footprint_heights`) or give a closed form.  A
    subclass that overrides :meth:`height` (or ``_fit_plane``) without overriding these hooks
    falls back to the generic ones, so an override is never bypassed.
    """

    def __init_subclass__(cls, **kwargs: Any) -> None:
        super().__init_subclass__(**kwargs)
        own = cls.__dict__
        if "_fit_plane" in own and "_plane_scalar" not in own:
            cls._plane_scalar = None  # type: ignore[assignment]  # no fast path: use _fit_plane
        elif "height" in own:
            if "_footprint_heights" not in own:
                cls._footprint_heights = Terrain._footprint_heights  # type: ignore[method-assign]
            if "_plane_scalar" not in own:
                cls._plane_scalar = Terrain._plane_scalar  # type: ignore[method-assign]

    @abstractmethod
    def height(self, x: Any, y: Any) -> np.ndarray:
        """Ground height (m) at world position(s) ``(x, y)`` (m); broadcast shape of x and y."""

    @abstractmethod
    def gradient(self, x: Any, y: Any) -> tuple[np.ndarray, np.ndarray]:
        """Slopes ``(dz/dX, dz/dY)`` (dimensionless) at ``(x, y)``; broadcast shape of x and y."""

    def resting_pose(self, x: Any, y: Any, theta: Any, vehicle: VehicleParams,
                     method: AttitudeMethod | str = AttitudeMethod.PATCH_PLANE
                     ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Ground height under the centre, pitch and roll of the vehicle resting on the terrain.

        Parameters
        ----------
        x, y : float or ndarray, shape (M,)
            World position of the vehicle centre (m).
        theta : float or ndarray, shape (M,)
            Heading (rad).
        vehicle : VehicleParams
            Footprint geometry (L, b, B).
        method : AttitudeMethod or str
            Footprint sampling of the plane fit (module docstring).

        Returns
        -------
        z_m, pitch_rad, roll_rad : ndarray, broadcast shape of x, y, theta
            Height of the fitted plane at the centre (m), pitch beta (rad, positive nose down) and
            roll gamma (rad, positive left side up).
        """
        method = _method(method)
        if (isinstance(x, _REAL) and isinstance(y, _REAL) and isinstance(theta, _REAL)
                and self._plane_scalar is not None):
            x, y, theta = float(x), float(y), float(theta)
            if math.isfinite(x + y + theta):  # NaN / inf keep the general path's semantics
                a, u, w = self._plane_scalar(x, y, theta, vehicle, method)
                return (np.float64(a), np.float64(0.0 - math.atan(u)),
                        np.float64(math.atan2(w, math.sqrt(1.0 + u * u))))
        return self._resting_pose_vectorised(x, y, theta, vehicle, method)

    def _resting_pose_vectorised(self, x: Any, y: Any, theta: Any, vehicle: VehicleParams,
                                 method: AttitudeMethod
                                 ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The general path of :meth:`resting_pose`: any shapes, one vectorised plane fit."""
        a, u, w = self._fit_plane(x, y, theta, vehicle, method)
        pitch = 0.0 - np.arctan(u)  # 0.0 - keeps a level pitch +0.0 rather than -0.0
        roll = np.arctan2(w, np.sqrt(1.0 + u * u))
        return _out(a), _out(pitch), _out(roll)

    def _plane_scalar(self, x: float, y: float, theta: float, vehicle: VehicleParams,
                      method: AttitudeMethod) -> tuple[float, float, float]:
        """Plane ``(a, u, w)`` under one finite pose: the same fit as :meth:`_fit_plane`, in
        Python floats with the fewest NumPy calls (one rotation product, one height evaluation
        of the K footprint points, one product with the fit operator)."""
        rot, op, k = _scalar_footprint(vehicle, method)
        xy = (rot @ np.array((x, y, math.cos(theta), math.sin(theta)))).reshape(2, k)
        return (op @ self._footprint_heights(xy)).tolist()

    def _footprint_heights(self, xy: np.ndarray) -> np.ndarray:
        """Heights (K,) at the K finite world points ``xy`` (2, K) (rows X, Y); :meth:`height`
        unless a subclass has a leaner evaluation for this one shape."""
        return self.height(xy[0], xy[1])

    def _kernel(self, vehicle: VehicleParams, method: AttitudeMethod) -> Any:
        """This terrain's constants of the scalar path for a footprint, memoised per instance.

        Built once per (vehicle, method) by ``self._build_kernel(rot, op, k)`` from the
        :func:`_scalar_footprint` data (for terrains that fold the footprint into their own
        evaluation).
        """
        cache = self.__dict__.setdefault("_kernels", {})
        key = (id(vehicle), method)
        hit = cache.get(key)
        if hit is not None and hit[0] is vehicle:
            return hit[1]
        data = self._build_kernel(*_scalar_footprint(vehicle, method))
        if len(cache) >= _SCALAR_FOOTPRINTS_MAX:
            cache.clear()
        cache[key] = (vehicle, data)
        return data

    def _build_kernel(self, rot: np.ndarray, op: np.ndarray, k: int) -> Any:
        """Hook of the scalar fast path: terrains that offer one override it (and
        ``_fast_resting_pose``); the others never reach it and take the vectorised path."""
        raise TypeError(f"{type(self).__name__} has no scalar fast path; "
                        "resting_pose() uses the vectorised one for it")

    def attitude(self, x: Any, y: Any, theta: Any, vehicle: VehicleParams,
                 method: AttitudeMethod | str = AttitudeMethod.PATCH_PLANE
                 ) -> tuple[np.ndarray, np.ndarray]:
        """Pitch and roll (rad) of the vehicle resting on its two contact patches.

        See :meth:`resting_pose` for the parameters; returns ``(pitch_rad, roll_rad)``.
        """
        _, pitch, roll = self.resting_pose(x, y, theta, vehicle, method)
        return pitch, roll

    def ground_height_under(self, x: Any, y: Any, theta: Any, vehicle: VehicleParams,
                            method: AttitudeMethod | str = AttitudeMethod.PATCH_PLANE
                            ) -> np.ndarray:
        """Height (m) of the fitted footprint plane at the vehicle centre (:meth:`resting_pose`)."""
        return self.resting_pose(x, y, theta, vehicle, method)[0]

    def _fit_plane(self, x: Any, y: Any, theta: Any, vehicle: VehicleParams,
                   method: AttitudeMethod) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        x, y, theta = np.broadcast_arrays(*(np.asarray(v, dtype=float) for v in (x, y, theta)))
        points, operator = _footprint(float(vehicle.contact_length_m),
                                      float(vehicle.track_gauge_m),
                                      float(vehicle.track_width_m), method)
        c = np.cos(theta)[..., None]
        s = np.sin(theta)[..., None]
        px, py = points[:, 0], points[:, 1]
        heights = self.height(x[..., None] + c * px - s * py, y[..., None] + s * px + c * py)
        coef = heights @ operator.T  # (..., 3): a, u, w
        return coef[..., 0], coef[..., 1], coef[..., 2]


# --------------------------------------------------------------------------------------------
# analytic terrains


@dataclass(frozen=True, kw_only=True)
class FlatTerrain(Terrain):
    """The plane z = 0 everywhere."""

    def height(self, x: Any, y: Any) -> np.ndarray:
        shape = np.broadcast_shapes(np.shape(x), np.shape(y))
        return _out(np.zeros(shape))

    def gradient(self, x: Any, y: Any) -> tuple[np.ndarray, np.ndarray]:
        shape = np.broadcast_shapes(np.shape(x), np.shape(y))
        return _out(np.zeros(shape)), _out(np.zeros(shape))

    def _plane_scalar(self, x: float, y: float, theta: float, vehicle: VehicleParams,
                      method: AttitudeMethod) -> tuple[float, float, float]:
        """Closed form: level ground at height 0 under every footprint."""
        return 0.0, 0.0, 0.0


@dataclass(frozen=True, kw_only=True)
class PlaneTerrain(Terrain):
    """A tilted plane ``z = height_m + slope_x X + slope_y Y``.

    Parameters
    ----------
    slope_x, slope_y : float
        Rise over run along world X (east) and Y (north), dimensionless (0.1 = 10 %).
    height_m : float
        Height at the world origin (m).
    """

    slope_x: float = 0.0
    slope_y: float = 0.0
    height_m: float = 0.0

    def __post_init__(self) -> None:
        for name in ("slope_x", "slope_y", "height_m"):
            object.__setattr__(self, name, _finite("PlaneTerrain", name, getattr(self, name)))

    def height(self, x: Any, y: Any) -> np.ndarray:
        x, y = np.asarray(x, dtype=float), np.asarray(y, dtype=float)
        return _out(self.height_m + self.slope_x * x + self.slope_y * y)

    def gradient(self, x: Any, y: Any) -> tuple[np.ndarray, np.ndarray]:
        shape = np.broadcast_shapes(np.shape(x), np.shape(y))
        return _out(np.full(shape, self.slope_x)), _out(np.full(shape, self.slope_y))

    def _plane_scalar(self, x: float, y: float, theta: float, vehicle: VehicleParams,
                      method: AttitudeMethod) -> tuple[float, float, float]:
        """Closed form (module docstring): the fit of a plane is the plane, for every footprint:
        ``a = h(x, y)``, ``u = s_x cos + s_y sin``, ``w = -s_x sin + s_y cos``."""
        c, s = math.cos(theta), math.sin(theta)
        sx, sy = self.slope_x, self.slope_y
        return self.height_m + sx * x + sy * y, sx * c + sy * s, sy * c - sx * s


@dataclass(frozen=True, kw_only=True)
class SinusoidComponent:
    """One plane wave ``A sin(2 pi X / lambda_x + 2 pi Y / lambda_y + phi)`` of a SinusoidTerrain.

    Parameters
    ----------
    amplitude_m : float
        Amplitude A (m), finite.
    wavelength_x_m, wavelength_y_m : float
        Wavelengths lambda_x, lambda_y along world X and Y (m), > 0; ``inf`` means the wave does
        not vary in that direction.
    phase_rad : float
        Phase phi (rad).
    """

    amplitude_m: float
    wavelength_x_m: float = math.inf
    wavelength_y_m: float = math.inf
    phase_rad: float = 0.0

    def __post_init__(self) -> None:
        owner = "SinusoidComponent"
        object.__setattr__(self, "amplitude_m", _finite(owner, "amplitude_m", self.amplitude_m))
        for name in ("wavelength_x_m", "wavelength_y_m"):
            object.__setattr__(self, name, _positive(owner, name, getattr(self, name), True))
        object.__setattr__(self, "phase_rad", _finite(owner, "phase_rad", self.phase_rad))

    @classmethod
    def coerce(cls, item: Any) -> "SinusoidComponent":
        """Accept a component, a mapping of its fields or an ``(A, lx, ly, phi)`` sequence."""
        if isinstance(item, cls):
            return item
        if isinstance(item, Mapping):
            names = {f.name for f in fields(cls)}
            unknown = sorted(set(item) - names)
            if unknown:
                raise InvalidTerrainError(
                    f"SinusoidTerrain.components entry {dict(item)!r} is not allowed: unknown "
                    f"key(s) {unknown}; allowed are {sorted(names)}")
            return cls(**item)
        if isinstance(item, Sequence) and not isinstance(item, str) and 1 <= len(item) <= 4:
            return cls(**dict(zip(("amplitude_m", "wavelength_x_m", "wavelength_y_m",
                                   "phase_rad"), item)))
        raise InvalidTerrainError(
            f"SinusoidTerrain.components entry {item!r} is not allowed: it must be "
            "(amplitude_m, wavelength_x_m, wavelength_y_m, phase_rad) or a mapping of those keys")


@dataclass(frozen=True, kw_only=True)
class SinusoidTerrain(Terrain):
    """A sum of plane waves ``z = sum_i A_i sin(2 pi (X / lx_i + Y / ly_i) + phi_i)``.

    Parameters
    ----------
    components : sequence
        At least one :class:`SinusoidComponent`, mapping of its fields, or tuple
        ``(amplitude_m, wavelength_x_m, wavelength_y_m, phase_rad)``; wavelength ``inf`` = no
        dependence on that coordinate.

    The gradient is analytic:
    ``dz/dX = sum_i A_i (2 pi / lx_i) cos(.)``, likewise for Y.
    """

    components: tuple[SinusoidComponent, ...]

    def __post_init__(self) -> None:
        items = self.components
        if isinstance(items, (Mapping, str)) or not isinstance(items, Sequence) or not items:
            raise InvalidTerrainError(
                f"SinusoidTerrain.components = {items!r} is not allowed: it must be a non-empty "
                "sequence of (amplitude_m, wavelength_x_m, wavelength_y_m, phase_rad)")
        comps = tuple(SinusoidComponent.coerce(c) for c in items)
        object.__setattr__(self, "components", comps)
        amp = np.array([k.amplitude_m for k in comps])
        kx = 2.0 * np.pi / np.array([k.wavelength_x_m for k in comps])  # 1/inf = 0: no dependence
        ky = 2.0 * np.pi / np.array([k.wavelength_y_m for k in comps])
        phase = np.array([k.phase_rad for k in comps])
        k_xy = np.ascontiguousarray(np.vstack((kx, ky)))  # (2, J): xy.T @ k_xy = kx X + ky Y
        for a in (amp, kx, ky, phase, k_xy):
            a.setflags(write=False)
        object.__setattr__(self, "_wave_arrays", (amp, kx, ky, phase, k_xy))

    def _waves(self, x: Any, y: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Amplitudes, wavenumbers kx, ky (rad/m) with trailing axis per component, and phases."""
        amp, kx, ky, phase, _ = self._wave_arrays
        x = np.asarray(x, dtype=float)[..., None]
        y = np.asarray(y, dtype=float)[..., None]
        arg = kx * x + ky * y + phase
        return amp, kx, ky, arg

    def _footprint_heights(self, xy: np.ndarray) -> np.ndarray:
        amp, _, _, phase, k_xy = self._wave_arrays
        arg = xy.T @ k_xy
        arg += phase
        return np.sin(arg, out=arg) @ amp

    def _build_kernel(self, rot: np.ndarray, op: np.ndarray, k: int
                      ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Wave phases of every (footprint point, component) as one product with the pose.

        ``arg = W @ (x, y, cos, sin) + phase`` (K J,) and ``(a, u, w) = sin(arg) @ Q`` with
        ``Q[(k, j)] = A_j op[:, k]``: the footprint rotation, the wave sum and the plane fit
        folded into two small products.
        """
        amp, _, _, phase, k_xy = self._wave_arrays
        n_waves = len(amp)
        # arg[k, j] = sum_r rot-row-block[r][k] . v * k_xy[r, j], rows r = X, Y
        w = np.einsum("rkc,rj->kjc", rot.reshape(2, k, 4), k_xy).reshape(k * n_waves, 4)
        q = (op.T[:, None, :] * amp[None, :, None]).reshape(k * n_waves, 3)
        phases = np.tile(phase, k)
        for a in (w, q, phases):
            a.setflags(write=False)
        return w, phases, q

    def _plane_scalar(self, x: float, y: float, theta: float, vehicle: VehicleParams,
                      method: AttitudeMethod) -> tuple[float, float, float]:
        w, phases, q = self._kernel(vehicle, method)
        arg = w @ np.array((x, y, math.cos(theta), math.sin(theta)))
        arg += phases
        return (np.sin(arg, out=arg) @ q).tolist()

    def height(self, x: Any, y: Any) -> np.ndarray:
        amp, _, _, arg = self._waves(x, y)
        return _out(np.sum(amp * np.sin(arg), axis=-1))

    def gradient(self, x: Any, y: Any) -> tuple[np.ndarray, np.ndarray]:
        amp, kx, ky, arg = self._waves(x, y)
        cos = amp * np.cos(arg)
        return _out(np.sum(cos * kx, axis=-1)), _out(np.sum(cos * ky, axis=-1))


# --------------------------------------------------------------------------------------------
# sampled terrains


def _nan_safe(v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Replace NaN by 0 for index arithmetic; return the mask to put NaN back."""
    bad = np.isnan(v)
    return np.where(bad, 0.0, v), bad


@dataclass(frozen=True, eq=False)
class GridTerrain(Terrain):
    """A height map on a regular grid, bilinearly interpolated.

    Parameters
    ----------
    heights : array_like, shape (n_y, n_x)
        Heights (m), finite, n_y >= 2 and n_x >= 2.  ``heights[i, j]`` is the height at
        ``X = origin_m[0] + j * dx``, ``Y = origin_m[1] + i * dy``: columns run east, rows run north
        (row 0 is the southern edge).
    origin_m : (float, float)
        World position of ``heights[0, 0]`` (m).
    spacing_m : float or (float, float)
        Node spacing ``(dx, dy)`` (m), > 0; one number for both.

    Notes
    -----
    Outside the grid the position is clamped to the nearest edge, so the height continues as the
    edge value and the slope across the edge is zero.  The gradient is the exact derivative of the
    bilinear interpolant (piecewise linear, discontinuous across cell boundaries).
    """

    heights: np.ndarray
    origin_m: tuple[float, float]
    spacing_m: float | tuple[float, float]

    def __post_init__(self) -> None:
        z = np.array(self.heights, dtype=float, copy=True)
        if z.ndim != 2 or min(z.shape) < 2:
            raise InvalidTerrainError(
                f"GridTerrain.heights of shape {z.shape} is not allowed: it must be a 2-D array "
                "with at least 2 rows and 2 columns")
        if not np.all(np.isfinite(z)):
            raise InvalidTerrainError(
                f"GridTerrain.heights contains {int(np.sum(~np.isfinite(z)))} NaN/inf value(s); "
                "all heights must be finite")
        z.setflags(write=False)
        object.__setattr__(self, "heights", z)
        object.__setattr__(self, "origin_m", _pair("GridTerrain", "origin_m", self.origin_m, False))
        object.__setattr__(self, "spacing_m",
                           _pair("GridTerrain", "spacing_m", self.spacing_m, True))
        yx = (np.array(self.origin_m[::-1])[:, None], np.array(self.spacing_m[::-1])[:, None])
        object.__setattr__(self, "_yx", yx)  # (row, column) = (Y, X) of _footprint_heights

    @classmethod
    def from_file(cls, path: str | Path, origin_m: tuple[float, float] = (0.0, 0.0), *,
                  spacing_m: float | tuple[float, float]) -> "GridTerrain":
        """Load a height map from ``.csv``/``.txt`` (comma-separated, ``#`` comments) or ``.npy``.

        The array layout is that of ``heights`` (rows north, columns east, row 0 southern edge).
        """
        path = Path(path)
        suffix = path.suffix.lower()
        if suffix not in (".csv", ".txt", ".npy"):
            raise InvalidTerrainError(
                f"GridTerrain.from_file path = {str(path)!r} is not allowed: the extension must be "
                ".csv, .txt or .npy")
        try:
            if suffix == ".npy":
                heights = np.load(path, allow_pickle=False)
            else:
                heights = np.loadtxt(path, delimiter=",", ndmin=2)
        except ValueError as exc:
            raise InvalidTerrainError(
                f"GridTerrain.from_file could not read heights from {str(path)!r}: {exc}") from exc
        return cls(heights, origin_m, spacing_m)

    def _cells(self, x: Any, y: Any) -> tuple[Any, ...]:
        """Cell indices, fractions and in-grid masks of each query point (clamped at the edges)."""
        x, y = np.broadcast_arrays(np.asarray(x, dtype=float), np.asarray(y, dtype=float))
        x, bad_x = _nan_safe(x)
        y, bad_y = _nan_safe(y)
        ny, nx = self.heights.shape
        fx = (x - self.origin_m[0]) / self.spacing_m[0]
        fy = (y - self.origin_m[1]) / self.spacing_m[1]
        inside_x = (fx >= 0) & (fx <= nx - 1)
        inside_y = (fy >= 0) & (fy <= ny - 1)
        fx = np.clip(fx, 0, nx - 1)
        fy = np.clip(fy, 0, ny - 1)
        j = np.minimum(fx.astype(int), nx - 2)
        i = np.minimum(fy.astype(int), ny - 2)
        return i, j, fy - i, fx - j, inside_x, inside_y, bad_x | bad_y

    def height(self, x: Any, y: Any) -> np.ndarray:
        i, j, ty, tx, _, _, bad = self._cells(x, y)
        z = self.heights
        lower = (1 - tx) * z[i, j] + tx * z[i, j + 1]
        upper = (1 - tx) * z[i + 1, j] + tx * z[i + 1, j + 1]
        return _out(np.where(bad, np.nan, (1 - ty) * lower + ty * upper))

    def _footprint_heights(self, xy: np.ndarray) -> np.ndarray:
        """:meth:`height` at finite points (2, K): ``map_coordinates`` of order 1 is the same
        bilinear interpolation, and its ``nearest`` mode the same clamping at the edges."""
        origin_yx, spacing_yx = self._yx
        return ndimage.map_coordinates(self.heights, (xy[::-1] - origin_yx) / spacing_yx,
                                       output=np.empty(xy.shape[1]), order=1, mode="nearest")

    def _build_kernel(self, rot: np.ndarray, op: np.ndarray, k: int
                      ) -> tuple[np.ndarray, np.ndarray, int]:
        """Grid (row, column) coordinates of the footprint points in one product:
        ``W @ ((y - Y0) / dy, (x - X0) / dx, cos, sin)`` (Y rows first: grid rows are Y)."""
        dx, dy = self.spacing_m
        w = np.vstack((rot[k:] / dy, rot[:k] / dx))
        w[:, :2] = np.repeat([[1.0, 0.0], [0.0, 1.0]], k, axis=0)
        w.setflags(write=False)
        return w, op, k

    def _plane_scalar(self, x: float, y: float, theta: float, vehicle: VehicleParams,
                      method: AttitudeMethod) -> tuple[float, float, float]:
        w, op, k = self._kernel(vehicle, method)
        (ox, oy), (dx, dy) = self.origin_m, self.spacing_m
        coords = w @ np.array(((y - oy) / dy, (x - ox) / dx, math.cos(theta), math.sin(theta)))
        heights = ndimage.map_coordinates(self.heights, coords.reshape(2, k), output=np.empty(k),
                                          order=1, mode="nearest")
        return (op @ heights).tolist()

    def gradient(self, x: Any, y: Any) -> tuple[np.ndarray, np.ndarray]:
        i, j, ty, tx, inside_x, inside_y, bad = self._cells(x, y)
        z = self.heights
        dzdx = ((1 - ty) * (z[i, j + 1] - z[i, j]) + ty * (z[i + 1, j + 1] - z[i + 1, j]))
        dzdy = ((1 - tx) * (z[i + 1, j] - z[i, j]) + tx * (z[i + 1, j + 1] - z[i, j + 1]))
        gx = np.where(inside_x, dzdx / self.spacing_m[0], 0.0)
        gy = np.where(inside_y, dzdy / self.spacing_m[1], 0.0)
        return _out(np.where(bad, np.nan, gx)), _out(np.where(bad, np.nan, gy))


@dataclass(frozen=True, kw_only=True)
class RandomTerrain(Terrain):
    """A seeded, smooth, zero-mean Gaussian random height field.

    White noise on a square grid is filtered in the Fourier domain so that the field has the
    squared-exponential correlation ``C(r) = exp(-r^2 / (2 l^2))`` (amplitude filter
    ``exp(-k^2 l^2 / 4)``), then shifted and scaled so that its nodes have mean 0 and standard
    deviation exactly ``amplitude_m``.  Heights and the spectrally differentiated slopes are
    interpolated with periodic cubic B-splines.

    Parameters
    ----------
    amplitude_m : float
        Standard deviation of the height (m), >= 0.
    correlation_length_m : float
        Correlation length l (m), > 0.
    seed : int
        Seed of the ``numpy.random.Generator``, >= 0; the same seed gives the identical field.
    extent_m : float
        Side of the square the field is generated on (m), > 0.
    centre_m : (float, float)
        World position of the square's centre (m).
    resolution_m : float, optional
        Grid spacing (m); ``correlation_length_m / 4`` by default (finer gives no visible change).

    Notes
    -----
    The field is periodic with period ``extent_m`` in X and Y (a property of FFT filtering), so it
    stays smooth everywhere but repeats; choose ``extent_m`` larger than the area driven.
    """

    amplitude_m: float
    correlation_length_m: float
    seed: int = 0
    extent_m: float = 100.0
    centre_m: tuple[float, float] = (0.0, 0.0)
    resolution_m: float | None = None
    _coeffs: np.ndarray = field(init=False, repr=False, compare=False)
    _spacing_m: float = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        owner = "RandomTerrain"
        amp = _finite(owner, "amplitude_m", self.amplitude_m)
        if amp < 0:
            raise InvalidTerrainError(
                f"{owner}.amplitude_m = {self.amplitude_m!r} is not allowed: it must be >= 0")
        ell = _positive(owner, "correlation_length_m", self.correlation_length_m)
        extent = _positive(owner, "extent_m", self.extent_m)
        if isinstance(self.seed, bool) or not isinstance(self.seed, (int, np.integer)) \
                or self.seed < 0:
            raise InvalidTerrainError(
                f"{owner}.seed = {self.seed!r} is not allowed: it must be an integer >= 0")
        res = ell / 4.0 if self.resolution_m is None else _positive(
            owner, "resolution_m", self.resolution_m)
        n = max(8, math.ceil(extent / res))
        if n > MAX_RANDOM_GRID_NODES:
            raise InvalidTerrainError(
                f"{owner}: extent_m / resolution_m = {extent} / {res} needs {n} nodes per side; "
                f"at most {MAX_RANDOM_GRID_NODES} are allowed (raise correlation_length_m or "
                "resolution_m, or lower extent_m)")
        for name, value in (("amplitude_m", amp), ("correlation_length_m", ell),
                            ("extent_m", extent), ("seed", int(self.seed))):
            object.__setattr__(self, name, value)
        object.__setattr__(self, "centre_m", _pair(owner, "centre_m", self.centre_m, False))
        object.__setattr__(self, "_spacing_m", extent / n)
        object.__setattr__(self, "_coeffs", self._build(n))
        # (row, column) = (Y, X) offsets of _lookup, for _footprint_heights
        object.__setattr__(self, "_centre_yx", np.array(self.centre_m[::-1])[:, None])

    def _build(self, n: int) -> np.ndarray:
        """Periodic spline coefficients of height, dz/dX and dz/dY, shape (3, n, n)."""
        rng = np.random.default_rng(self.seed)
        k = 2.0 * np.pi * np.fft.fftfreq(n, d=self._spacing_m)
        ky, kx = np.meshgrid(k, k, indexing="ij")  # rows are Y, columns are X
        spectrum = np.fft.fft2(rng.standard_normal((n, n)))
        spectrum *= np.exp(-(kx**2 + ky**2) * self.correlation_length_m**2 / 4.0)
        spectrum[0, 0] = 0.0  # zero mean
        z = np.fft.ifft2(spectrum).real
        std = float(np.std(z))
        scale = self.amplitude_m / std if std > 0 else 0.0
        fields_ = [z, np.fft.ifft2(1j * kx * spectrum).real, np.fft.ifft2(1j * ky * spectrum).real]
        coeffs = np.stack([ndimage.spline_filter(scale * f, order=3, mode="grid-wrap")
                           for f in fields_])
        coeffs.setflags(write=False)
        return coeffs

    def _lookup(self, which: slice, x: Any, y: Any) -> np.ndarray:
        x, y = np.broadcast_arrays(np.asarray(x, dtype=float), np.asarray(y, dtype=float))
        x, bad_x = _nan_safe(x)
        y, bad_y = _nan_safe(y)
        half = 0.5 * self.extent_m
        coords = np.stack(((y - self.centre_m[1] + half) / self._spacing_m,
                           (x - self.centre_m[0] + half) / self._spacing_m))
        flat = coords.reshape(2, -1)
        out = [ndimage.map_coordinates(c, flat, order=3, mode="grid-wrap", prefilter=False)
               for c in self._coeffs[which]]
        return np.where(bad_x | bad_y, np.nan, np.stack(out).reshape((-1,) + x.shape))

    def height(self, x: Any, y: Any) -> np.ndarray:
        return _out(self._lookup(slice(0, 1), x, y)[0])

    def _footprint_heights(self, xy: np.ndarray) -> np.ndarray:
        """:meth:`height` for finite points (2, K): one spline evaluation, no reshaping."""
        coords = xy[::-1] - self._centre_yx
        coords += 0.5 * self.extent_m
        coords /= self._spacing_m
        return ndimage.map_coordinates(self._coeffs[0], coords, output=np.empty(xy.shape[1]),
                                       order=3, mode="grid-wrap", prefilter=False)

    def _build_kernel(self, rot: np.ndarray, op: np.ndarray, k: int
                      ) -> tuple[np.ndarray, np.ndarray, int]:
        """Spline (row, column) coordinates of the footprint points in one product.

        ``coords = W @ ((y - c_y + E/2) / h, (x - c_x + E/2) / h, cos, sin)``: the Y rows of
        ``rot`` first (spline rows are Y), the rotation columns divided by the spacing h.
        """
        w = np.vstack((rot[k:], rot[:k]))
        w[:, 2:] /= self._spacing_m
        w[:, :2] = np.repeat([[1.0, 0.0], [0.0, 1.0]], k, axis=0)
        w.setflags(write=False)
        return w, op, k

    def _plane_scalar(self, x: float, y: float, theta: float, vehicle: VehicleParams,
                      method: AttitudeMethod) -> tuple[float, float, float]:
        w, op, k = self._kernel(vehicle, method)
        half, h = 0.5 * self.extent_m, self._spacing_m
        cx, cy = self.centre_m
        coords = w @ np.array(((y - cy + half) / h, (x - cx + half) / h,
                               math.cos(theta), math.sin(theta)))
        heights = ndimage.map_coordinates(self._coeffs[0], coords.reshape(2, k),
                                          output=np.empty(k), order=3, mode="grid-wrap",
                                          prefilter=False)
        return (op @ heights).tolist()

    def gradient(self, x: Any, y: Any) -> tuple[np.ndarray, np.ndarray]:
        g = self._lookup(slice(1, 3), x, y)
        return _out(g[0]), _out(g[1])


@dataclass(frozen=True, eq=False)
class CompositeTerrain(Terrain):
    """The sum of several terrains, e.g. a slope plus undulation: ``z = sum_i h_i(X, Y)``.

    Parameters
    ----------
    parts : sequence of Terrain
        At least one terrain.
    """

    parts: tuple[Terrain, ...]

    def __post_init__(self) -> None:
        parts = tuple(self.parts) if isinstance(self.parts, Sequence) else ()
        if not parts or not all(isinstance(p, Terrain) for p in parts):
            raise InvalidTerrainError(
                f"CompositeTerrain.parts = {self.parts!r} is not allowed: it must be a non-empty "
                "sequence of Terrain objects")
        object.__setattr__(self, "parts", parts)

    def height(self, x: Any, y: Any) -> np.ndarray:
        return _out(np.asarray(sum(np.asarray(p.height(x, y)) for p in self.parts), dtype=float))

    def _footprint_heights(self, xy: np.ndarray) -> np.ndarray:
        return np.asarray(sum(p._footprint_heights(xy) for p in self.parts), dtype=float)

    def _plane_scalar(self, x: float, y: float, theta: float, vehicle: VehicleParams,
                      method: AttitudeMethod) -> tuple[float, float, float]:
        """The fit is linear in the heights: the fit of the sum is the sum of the parts' fits."""
        a = u = w = 0.0
        for part in self.parts:
            fit = part._plane_scalar
            if fit is None:  # a part with its own _fit_plane: fit the summed heights instead
                return Terrain._plane_scalar(self, x, y, theta, vehicle, method)
            pa, pu, pw = fit(x, y, theta, vehicle, method)
            a += pa
            u += pu
            w += pw
        return a, u, w

    def gradient(self, x: Any, y: Any) -> tuple[np.ndarray, np.ndarray]:
        grads = [p.gradient(x, y) for p in self.parts]
        gx = np.asarray(sum(np.asarray(g[0]) for g in grads), dtype=float)
        gy = np.asarray(sum(np.asarray(g[1]) for g in grads), dtype=float)
        return _out(gx), _out(gy)


# --------------------------------------------------------------------------------------------
# factory


def _grid_from_spec(path: str | Path | None = None, heights: Any = None,
                    origin_m: tuple[float, float] = (0.0, 0.0),
                    spacing_m: float | tuple[float, float] | None = None) -> GridTerrain:
    if (path is None) == (heights is None):
        raise InvalidTerrainError(
            "terrain kind 'grid' needs exactly one of 'path' (a .csv/.txt/.npy file) or "
            "'heights' (a 2-D array)")
    if spacing_m is None:
        raise InvalidTerrainError("terrain kind 'grid' needs 'spacing_m' (node spacing, m, > 0)")
    if path is not None:
        return GridTerrain.from_file(path, origin_m, spacing_m=spacing_m)
    return GridTerrain(heights, origin_m, spacing_m)


def _composite_from_spec(parts: Sequence[Any] = ()) -> CompositeTerrain:
    if isinstance(parts, (str, Mapping)) or not isinstance(parts, Sequence) or not parts:
        raise InvalidTerrainError(
            f"terrain kind 'composite' parts = {parts!r} is not allowed: it must be a non-empty "
            "list of terrain specs (mappings with a 'kind' key) or Terrain objects")
    built = []
    for part in parts:
        if isinstance(part, Terrain):
            built.append(part)
        elif isinstance(part, Mapping) and "kind" in part:
            params = dict(part)
            built.append(terrain_from_spec(params.pop("kind"), **params))
        else:
            raise InvalidTerrainError(
                f"terrain kind 'composite' part {part!r} is not allowed: each part must be a "
                "mapping with a 'kind' key or a Terrain")
    return CompositeTerrain(tuple(built))


_BUILDERS: dict[str, tuple[Any, tuple[str, ...]]] = {
    "flat": (FlatTerrain, ()),
    "plane": (PlaneTerrain, ("slope_x", "slope_y", "height_m")),
    "sinusoid": (SinusoidTerrain, ("components",)),
    "random": (RandomTerrain, ("amplitude_m", "correlation_length_m", "seed", "extent_m",
                               "centre_m", "resolution_m")),
    "grid": (_grid_from_spec, ("path", "heights", "origin_m", "spacing_m")),
    "composite": (_composite_from_spec, ("parts",)),
}


def terrain_from_spec(kind: str, **params: Any) -> Terrain:
    """Build a terrain from a scenario specification.

    Parameters
    ----------
    kind : str
        One of ``flat``, ``plane``, ``sinusoid``, ``random``, ``grid``, ``composite``.
    **params
        The constructor parameters of that kind: ``plane``: slope_x, slope_y, height_m;
        ``sinusoid``: components; ``random``: amplitude_m, correlation_length_m, seed, extent_m,
        centre_m, resolution_m; ``grid``: path *or* heights, origin_m, spacing_m (a relative path
        is used as given, i.e. relative to the working directory; the scenario loader resolves it);
        ``composite``: parts, a list of specs (mappings with a ``kind`` key) or Terrain objects.

    Raises
    ------
    InvalidTerrainError
        For an unknown kind or parameter (the message names the allowed ones) or a bad value.
    """
    key = str(kind).strip().lower()
    if key not in _BUILDERS:
        raise InvalidTerrainError(
            f"terrain kind = {kind!r} is not allowed: choose one of {', '.join(_BUILDERS)}")
    builder, allowed = _BUILDERS[key]
    unknown = sorted(set(params) - set(allowed))
    if unknown:
        raise InvalidTerrainError(
            f"terrain kind {key!r} does not take parameter(s) {unknown}; allowed are "
            f"{list(allowed) or 'none'}")
    try:
        return builder(**params)
    except TypeError as exc:  # a required parameter is missing
        raise InvalidTerrainError(f"terrain kind {key!r}: {exc}") from exc
