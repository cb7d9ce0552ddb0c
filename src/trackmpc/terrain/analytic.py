"""Closed-form terrains: the level plane z = 0 and a tilted plane.

On a plane ``h = h0 + s_x X + s_y Y`` the footprint fit (:mod:`trackmpc.terrain.base`) is
exact for every footprint, with ``a = h(x, y)``, ``u = s_x cos(theta) + s_y sin(theta)`` and
``w = -s_x sin(theta) + s_y cos(theta)``; the scalar fast path uses this closed form.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from trackmpc._validate import Real, Validated, param
from trackmpc.errors import InvalidTerrainError
from trackmpc.model.vehicle import VehicleParams
from trackmpc.terrain.base import Terrain, as_result
from trackmpc.terrain.footprint import AttitudeMethod

__all__ = ["FlatTerrain", "PlaneTerrain"]


@dataclass(frozen=True, kw_only=True)
class FlatTerrain(Terrain, Validated):
    """The plane z = 0 everywhere."""

    _error = InvalidTerrainError

    def height(self, x: Any, y: Any) -> np.ndarray:
        shape = np.broadcast_shapes(np.shape(x), np.shape(y))
        return as_result(np.zeros(shape))

    def gradient(self, x: Any, y: Any) -> tuple[np.ndarray, np.ndarray]:
        shape = np.broadcast_shapes(np.shape(x), np.shape(y))
        return as_result(np.zeros(shape)), as_result(np.zeros(shape))

    def _plane_scalar(
        self, x: float, y: float, theta: float, vehicle: VehicleParams, method: AttitudeMethod
    ) -> tuple[float, float, float]:
        """Closed form: level ground at height 0 under every footprint."""
        return 0.0, 0.0, 0.0


@dataclass(frozen=True, kw_only=True)
class PlaneTerrain(Terrain, Validated):
    """A tilted plane ``z = height_m + slope_x X + slope_y Y``.

    Parameters
    ----------
    slope_x, slope_y : float
        Rise over run along world X (east) and Y (north), dimensionless (0.1 = 10 %).
    height_m : float
        Height at the world origin (m).
    """

    _error = InvalidTerrainError

    slope_x: float = param(0.0, Real())
    slope_y: float = param(0.0, Real())
    height_m: float = param(0.0, Real())

    def height(self, x: Any, y: Any) -> np.ndarray:
        x, y = np.asarray(x, dtype=float), np.asarray(y, dtype=float)
        return as_result(self.height_m + self.slope_x * x + self.slope_y * y)

    def gradient(self, x: Any, y: Any) -> tuple[np.ndarray, np.ndarray]:
        shape = np.broadcast_shapes(np.shape(x), np.shape(y))
        return as_result(np.full(shape, self.slope_x)), as_result(np.full(shape, self.slope_y))

    def _plane_scalar(
        self, x: float, y: float, theta: float, vehicle: VehicleParams, method: AttitudeMethod
    ) -> tuple[float, float, float]:
        """Closed form (module docstring): the fit of a plane is the plane, for every footprint:
        ``a = h(x, y)``, ``u = s_x cos + s_y sin``, ``w = -s_x sin + s_y cos``."""
        c, s = math.cos(theta), math.sin(theta)
        sx, sy = self.slope_x, self.slope_y
        return self.height_m + sx * x + sy * y, sx * c + sy * s, sy * c - sx * s
