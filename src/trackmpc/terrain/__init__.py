"""Terrain height fields and the attitude of a tracked vehicle resting on them.

Frames (REP 103): world X east, Y north, Z up; body x forward, y left, z up; Z-Y-X Euler angles
yaw theta, pitch beta, roll gamma.  A terrain is a height field ``z = h(X, Y)`` (m) with gradient
``(dh/dX, dh/dY)`` (dimensionless rise over run).

Attitude under the track footprint.  The terrain height is read at sample points of the two track
contact patches (:mod:`~trackmpc.terrain.footprint`; ``AttitudeMethod.CORNERS``: the 8 patch
corners; ``PATCH_PLANE``: the centres of a 5 x 2 grid of cells on each patch) and a plane
``z = a + u x + w y`` is fitted by least squares in the heading frame
(:meth:`Terrain.footprint_plane`): ``a`` is the ground height under the vehicle centre, ``u`` the
slope along the heading and ``w`` the slope to the left.  Then (derivation in
:mod:`~trackmpc.terrain.base`) pitch ``beta = -atan(u)`` (positive nose down) and roll
``gamma = atan2(w, sqrt(1 + u^2))`` (positive left side up).

Height fields: ``FlatTerrain`` and ``PlaneTerrain`` (closed-form attitude), ``SinusoidTerrain``
(sum of plane waves), ``RandomTerrain`` (seeded, periodic Gaussian random field),
``Iso8608Terrain`` (seeded ISO 8608 roughness class), ``RutTerrain`` (rut grooves along rows),
``GridTerrain`` (bilinear interpolation of a height map) and ``CompositeTerrain`` (sum of
terrains); ``terrain_from_spec`` builds them from a scenario's ``terrain`` mapping.
"""

from trackmpc.errors import InvalidTerrainError
from trackmpc.terrain.analytic import FlatTerrain, PlaneTerrain
from trackmpc.terrain.base import Terrain
from trackmpc.terrain.composite import CompositeTerrain
from trackmpc.terrain.footprint import (
    PATCH_SAMPLES_ACROSS,
    PATCH_SAMPLES_ALONG,
    AttitudeMethod,
    footprint_points,
)
from trackmpc.terrain.grid import GridTerrain
from trackmpc.terrain.random_field import RandomTerrain
from trackmpc.terrain.roughness import Iso8608Terrain, RoughnessClass, class_psd_m3
from trackmpc.terrain.ruts import RutTerrain
from trackmpc.terrain.sinusoid import SinusoidComponent, SinusoidTerrain
from trackmpc.terrain.spec import terrain_from_spec
from trackmpc.terrain.spectral import MAX_RANDOM_GRID_NODES

__all__ = [
    "MAX_RANDOM_GRID_NODES",
    "PATCH_SAMPLES_ACROSS",
    "PATCH_SAMPLES_ALONG",
    "AttitudeMethod",
    "CompositeTerrain",
    "FlatTerrain",
    "GridTerrain",
    "InvalidTerrainError",
    "Iso8608Terrain",
    "PlaneTerrain",
    "RandomTerrain",
    "RoughnessClass",
    "RutTerrain",
    "SinusoidComponent",
    "SinusoidTerrain",
    "Terrain",
    "class_psd_m3",
    "footprint_points",
    "terrain_from_spec",
]
