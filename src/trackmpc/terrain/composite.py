"""Sums of terrains, e.g. a slope plus undulation: ``z = sum_i h_i(X, Y)``."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from trackmpc._validate import InstanceOf, Validated, Vector, param
from trackmpc.errors import InvalidTerrainError
from trackmpc.model.vehicle import VehicleParams
from trackmpc.terrain.analytic import FlatTerrain
from trackmpc.terrain.base import Terrain, as_result
from trackmpc.terrain.footprint import AttitudeMethod

__all__ = ["CompositeTerrain"]


@dataclass(frozen=True, eq=False)
class CompositeTerrain(Terrain, Validated):
    """The sum of several terrains, e.g. a slope plus undulation: ``z = sum_i h_i(X, Y)``.

    Parameters
    ----------
    parts : sequence of Terrain
        At least one terrain.
    """

    _error = InvalidTerrainError

    parts: tuple[Terrain, ...] = param(
        constraint=Vector(InstanceOf(Terrain, example=FlatTerrain), min_length=1)
    )

    def height(self, x: Any, y: Any) -> np.ndarray:
        return as_result(
            np.asarray(sum(np.asarray(p.height(x, y)) for p in self.parts), dtype=float)
        )

    def _footprint_heights(self, xy: np.ndarray) -> np.ndarray:
        return np.asarray(sum(p._footprint_heights(xy) for p in self.parts), dtype=float)

    def _plane_scalar(
        self, x: float, y: float, theta: float, vehicle: VehicleParams, method: AttitudeMethod
    ) -> tuple[float, float, float]:
        """The fit is linear in the heights: the fit of the sum is the sum of the parts' fits."""
        a = u = w = 0.0
        for part in self.parts:
            fit = part._plane_scalar
            if fit is None:  # a part with its own footprint_plane: fit the summed heights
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
        return as_result(gx), as_result(gy)
