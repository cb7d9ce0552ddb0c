"""The :class:`Terrain` interface: a height field and the attitude of a vehicle resting on it.

Frames (REP 103): world X east, Y north, Z up; body x forward, y left, z up; Z-Y-X Euler angles
yaw theta, pitch beta, roll gamma.  A terrain is a height field ``z = h(X, Y)`` (m) with gradient
``(dh/dX, dh/dY)`` (dimensionless rise over run).

The heights under the footprint (:mod:`trackmpc.terrain.footprint`) are fitted by the plane
``z = a + u x + w y`` in the heading frame: ``a`` is the ground height under the vehicle centre,
``u`` the slope along the heading and ``w`` the slope to the left.  With body z along the plane
normal ``n ~ (-u, -w, 1)`` and body x the heading direction projected vertically onto the plane
(so that yaw stays the heading of the body x-axis, as in Z-Y-X angles), the rotation
``R = Rz(theta) Ry(beta) Rx(gamma)`` gives::

    body x in world = (c_th c_b, s_th c_b, -s_b)        ->  beta  = -atan(u)
    body z in world (heading frame) = (s_b c_g, -s_g, c_b c_g) = n / |n|
                                                        ->  gamma = atan2(w, sqrt(1 + u^2))

so positive pitch is nose down (driving uphill gives negative pitch) and positive roll is left side
up.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from typing import Any, cast

import numpy as np

from trackmpc.model.vehicle import VehicleParams
from trackmpc.terrain.footprint import (
    CACHE_MAX,
    AttitudeMethod,
    fit_operator,
    parse_method,
    scalar_footprint,
)

__all__ = ["Terrain", "as_result", "nan_safe"]

#: Python types taken by the scalar fast path (np.float64 is a float subclass, bool an int one).
_REAL = (float, int)


def as_result(a: np.ndarray) -> np.ndarray:
    """Return arrays unchanged and 0-d results as NumPy float scalars."""
    return a[()]


def nan_safe(v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Replace NaN by 0 for index arithmetic; return the mask to put NaN back."""
    bad = np.isnan(v)
    return np.where(bad, 0.0, v), bad


class Terrain(ABC):
    """A height field ``z = h(X, Y)`` (m) over the world plane, with the vehicle's attitude on it.

    Subclasses implement :meth:`height` and :meth:`gradient`; both broadcast over array inputs and
    return 0-d results (NumPy float scalars) for scalar inputs.  A subclass may also override
    :meth:`footprint_plane` (the plane fit under the footprint) to change the attitude.

    Scalar poses (Python or NumPy float/int ``x``, ``y``, ``theta``, all finite) take a fast path
    (:meth:`_plane_scalar`): the simulator calls :meth:`resting_pose` once or more per plant step.
    It evaluates the same footprint fit as the vectorised path (equal to round-off); a subclass
    may speed up its footprint heights (:meth:`_footprint_heights`) or give a closed form.  A
    subclass that overrides :meth:`height` (or :meth:`footprint_plane`) without overriding these
    hooks falls back to the generic ones, so an override is never bypassed.
    """

    def __init_subclass__(cls, **kwargs: Any) -> None:
        super().__init_subclass__(**kwargs)
        own = cls.__dict__
        if "footprint_plane" in own and "_plane_scalar" not in own:
            cls._plane_scalar = None  # type: ignore[assignment]  # no fast path: use the fit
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

    def resting_pose(
        self,
        x: Any,
        y: Any,
        theta: Any,
        vehicle: VehicleParams,
        method: AttitudeMethod | str = AttitudeMethod.PATCH_PLANE,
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
            Footprint sampling of the plane fit (:mod:`trackmpc.terrain.footprint`).

        Returns
        -------
        z_m, pitch_rad, roll_rad : ndarray, broadcast shape of x, y, theta
            Height of the fitted plane at the centre (m), pitch beta (rad, positive nose down) and
            roll gamma (rad, positive left side up).
        """
        method = parse_method(method)
        if (
            isinstance(x, _REAL)
            and isinstance(y, _REAL)
            and isinstance(theta, _REAL)
            and self._plane_scalar is not None
        ):
            x, y, theta = float(x), float(y), float(theta)
            if math.isfinite(x + y + theta):  # NaN / inf keep the general path's semantics
                a0, u0, w0 = self._plane_scalar(x, y, theta, vehicle, method)
                # NumPy float scalars, as as_result gives for 0-d input
                return cast(
                    "tuple[np.ndarray, np.ndarray, np.ndarray]",
                    (
                        np.float64(a0),
                        np.float64(0.0 - math.atan(u0)),
                        np.float64(math.atan2(w0, math.sqrt(1.0 + u0 * u0))),
                    ),
                )
        a, u, w = self.footprint_plane(x, y, theta, vehicle, method)
        pitch = 0.0 - np.arctan(u)  # 0.0 - keeps a level pitch +0.0 rather than -0.0
        roll = np.arctan2(w, np.sqrt(1.0 + u * u))
        return as_result(a), as_result(pitch), as_result(roll)

    def footprint_plane(
        self,
        x: Any,
        y: Any,
        theta: Any,
        vehicle: VehicleParams,
        method: AttitudeMethod | str = AttitudeMethod.PATCH_PLANE,
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The plane ``z = a + u x + w y`` fitted to the heights under the footprint.

        ``x`` is along the heading and ``y`` to its left, from the vehicle centre (module
        docstring); the parameters are those of :meth:`resting_pose`, vectorised the same way.

        Returns
        -------
        a_m, u, w : ndarray, broadcast shape of x, y, theta
            Height of the plane at the centre (m), its slope along the heading and to the left
            (dimensionless rise over run).
        """
        points, operator = fit_operator(vehicle, parse_method(method))
        x, y, theta = np.broadcast_arrays(*(np.asarray(v, dtype=float) for v in (x, y, theta)))
        c = np.cos(theta)[..., None]
        s = np.sin(theta)[..., None]
        px, py = points[:, 0], points[:, 1]
        heights = self.height(x[..., None] + c * px - s * py, y[..., None] + s * px + c * py)
        coef = heights @ operator.T  # (..., 3): a, u, w
        return as_result(coef[..., 0]), as_result(coef[..., 1]), as_result(coef[..., 2])

    def attitude(
        self,
        x: Any,
        y: Any,
        theta: Any,
        vehicle: VehicleParams,
        method: AttitudeMethod | str = AttitudeMethod.PATCH_PLANE,
    ) -> tuple[np.ndarray, np.ndarray]:
        """Pitch and roll (rad) of the vehicle resting on its two contact patches.

        See :meth:`resting_pose` for the parameters; returns ``(pitch_rad, roll_rad)``.
        """
        _, pitch, roll = self.resting_pose(x, y, theta, vehicle, method)
        return pitch, roll

    def ground_height_under(
        self,
        x: Any,
        y: Any,
        theta: Any,
        vehicle: VehicleParams,
        method: AttitudeMethod | str = AttitudeMethod.PATCH_PLANE,
    ) -> np.ndarray:
        """Height (m) of the fitted footprint plane at the vehicle centre (:meth:`resting_pose`)."""
        return self.resting_pose(x, y, theta, vehicle, method)[0]

    # -------------------------------------------------------------- scalar fast path (hooks)

    def _plane_scalar(
        self, x: float, y: float, theta: float, vehicle: VehicleParams, method: AttitudeMethod
    ) -> tuple[float, float, float]:
        """Plane ``(a, u, w)`` under one finite pose: the same fit as :meth:`footprint_plane`,
        in Python floats with the fewest NumPy calls (one rotation product, one height
        evaluation of the K footprint points, one product with the fit operator)."""
        rot, op, k = scalar_footprint(vehicle, method)
        xy = (rot @ np.array((x, y, math.cos(theta), math.sin(theta)))).reshape(2, k)
        return (op @ self._footprint_heights(xy)).tolist()

    def _footprint_heights(self, xy: np.ndarray) -> np.ndarray:
        """Heights (K,) at the K finite world points ``xy`` (2, K) (rows X, Y); :meth:`height`
        unless a subclass has a leaner evaluation for this one shape."""
        return self.height(xy[0], xy[1])

    def _kernel(self, vehicle: VehicleParams, method: AttitudeMethod) -> Any:
        """This terrain's constants of the scalar path for a footprint, memoised per instance.

        Built once per (vehicle, method) by ``self._build_kernel(rot, op, k)`` from the
        :func:`~trackmpc.terrain.footprint.scalar_footprint` data (for terrains that fold the
        footprint into their own evaluation).
        """
        cache = self.__dict__.setdefault("_kernels", {})
        key = (id(vehicle), method)
        hit = cache.get(key)
        if hit is not None and hit[0] is vehicle:
            return hit[1]
        data = self._build_kernel(*scalar_footprint(vehicle, method))
        if len(cache) >= CACHE_MAX:
            cache.clear()
        cache[key] = (vehicle, data)
        return data

    def _build_kernel(self, rot: np.ndarray, op: np.ndarray, k: int) -> Any:
        """Hook of the scalar fast path: terrains that fold the footprint into their own
        evaluation override it (and call :meth:`_kernel` from their ``_plane_scalar``)."""
        raise TypeError(
            f"{type(self).__name__} has no footprint kernel; only terrains that "
            "override _build_kernel may call _kernel"
        )
