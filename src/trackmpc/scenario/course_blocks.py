"""The course blocks of the scenario schema: ``reference``, ``terrain``, ``start``.

What to drive and where: the reference path (a built-in shape or waypoints, its speed), the
ground it runs on and where the vehicle starts relative to the path.  Each block is a pydantic
model and a builder that turns it into a :class:`~trackmpc.reference.Reference` or a
:class:`~trackmpc.terrain.Terrain`; a builder's error names the block.  Part of
:mod:`trackmpc.scenario.spec`, which re-exports the models::

    reference:
      shape: orchard_rows             # or waypoints: [[x, y], [x, y, z], ...] (metres)
      params: {n_rows: 3, row_length_m: 12, row_spacing_m: 3}
      speed_mps: 0.4
    terrain: {kind: sinusoid, components: [[0.1, 8.0, .inf, 0.0]]}
    start: {offset_m: [0, 0], heading_offset_rad: 0}
"""

from __future__ import annotations

import math
from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field, field_validator, model_validator

from trackmpc.errors import ScenarioError
from trackmpc.model.vehicle import VehicleParams
from trackmpc.reference import Reference, ReferenceShape, reference_from_shape
from trackmpc.scenario.specfile import StrictModel as _Strict
from trackmpc.terrain import Terrain, terrain_from_spec

__all__ = [
    "MAX_EXTENT_M",
    "ReferenceSpec",
    "StartSpec",
    "TerrainSpec",
    "build_reference",
    "build_terrain",
]


#: Largest coordinate or length a scenario may give (m): larger paths would not fit in memory.
MAX_EXTENT_M = 1e5


class ReferenceSpec(_Strict):
    shape: ReferenceShape | None = Field(
        None, description="a built-in shape (its parameters under params); or give waypoints"
    )
    params: dict[str, Any] = Field(
        default_factory=dict, description="the shape's parameters (table below)"
    )
    waypoints: list[list[float]] | None = Field(
        None,
        description="[[x, y], ...] or [[x, y, z], ...] (m), through which a cubic spline "
        "is fitted: give them densely",
    )
    speed_mps: float = Field(0.4, gt=0, le=3.0, description="cruise speed along the path")
    smoothing: float = Field(
        0.0, ge=0, description="spline smoothing of the waypoints (m^2; 0 interpolates)"
    )
    max_lateral_accel_mps2: float | None = Field(
        None,
        gt=0,
        description="slow down where curvature x speed^2 would exceed this (null: no limit)",
    )
    origin_m: tuple[float, float] = Field((0.0, 0.0), description="where a shape starts (m)")
    heading_rad: float = Field(0.0, description="the heading a shape starts with")

    @field_validator("waypoints")
    @classmethod
    def _bounded_waypoints(cls, value: list[list[float]] | None) -> list[list[float]] | None:
        if value is not None and any(
            not math.isfinite(c) or abs(c) > MAX_EXTENT_M for p in value for c in p
        ):
            raise ValueError(f"waypoint coordinates must be finite and within +-{MAX_EXTENT_M:g} m")
        return value

    @field_validator("params")
    @classmethod
    def _bounded_params(cls, value: dict[str, Any]) -> dict[str, Any]:
        for key, v in value.items():
            if (
                isinstance(v, (int, float))
                and not isinstance(v, bool)
                and (not math.isfinite(v) or abs(v) > MAX_EXTENT_M)
            ):
                raise ValueError(
                    f"params.{key} = {v!r} must be finite and within +-{MAX_EXTENT_M:g}"
                )
        return value

    @model_validator(mode="after")
    def _one_geometry(self) -> ReferenceSpec:
        if (self.shape is None) == (self.waypoints is None):
            raise ValueError("give exactly one of 'shape' or 'waypoints'")
        if self.waypoints is not None and self.params:
            raise ValueError("'params' belongs to 'shape'; waypoints take none")
        return self


class TerrainSpec(BaseModel):
    """``kind`` plus that kind's parameters (checked by
    :func:`trackmpc.terrain.terrain_from_spec`)."""

    model_config = ConfigDict(extra="allow", frozen=True, ser_json_inf_nan="strings")
    kind: Literal["flat", "plane", "sinusoid", "random", "grid", "iso8608", "ruts", "composite"] = (
        "flat"
    )


class StartSpec(_Strict):
    offset_m: tuple[float, float] = Field(
        (0.0, 0.0), description="start position relative to the reference's start (m)"
    )
    heading_offset_rad: float = Field(
        0.0, ge=-math.pi, le=math.pi, description="start heading relative to the reference's"
    )


def build_terrain(spec: TerrainSpec) -> Terrain:
    """The terrain of a ``terrain`` block."""
    params = {k: v for k, v in (spec.model_extra or {}).items()}
    try:
        return terrain_from_spec(spec.kind, **params)
    except ValueError as exc:
        raise ScenarioError(f"field terrain: {exc}") from None


def build_reference(spec: ReferenceSpec, terrain: Terrain, vehicle: VehicleParams) -> Reference:
    """The reference of a ``reference`` block on ``terrain`` for ``vehicle``."""
    common: dict[str, Any] = dict(
        terrain=terrain, vehicle=vehicle, max_lateral_accel_mps2=spec.max_lateral_accel_mps2
    )
    try:
        if spec.shape is not None:
            return reference_from_shape(
                spec.shape,
                spec.speed_mps,
                origin_m=spec.origin_m,
                heading_rad=spec.heading_rad,
                **common,
                **spec.params,
            )
        return Reference.from_waypoints(
            spec.waypoints, spec.speed_mps, smoothing=spec.smoothing, **common
        )
    except (ValueError, TypeError) as exc:
        raise ScenarioError(f"field reference: {exc}") from None
