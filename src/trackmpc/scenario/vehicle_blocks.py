"""The vehicle blocks of the scenario schema: ``payload``, ``vehicle``, ``controller_vehicle``.

``vehicle`` changes fields of the true vehicle's :class:`~trackmpc.model.vehicle.VehicleParams`
(Table 1 defaults), ``controller_vehicle`` those of the vehicle the controller is told about,
``payload`` is carried by the true vehicle only.  The ranges of the vehicle keys are
VehicleParams' own, so they are written once (the error names the field).  Part of
:mod:`trackmpc.scenario.spec`, which re-exports the models::

    payload: {mass_kg: 50, position_m: [0.0, 0.0, 0.45]}
    vehicle: {gnss_antenna_m: [0, 0, 1.0]}
    controller_vehicle: {mass_kg: 220}
"""

from __future__ import annotations

import math

from pydantic import ConfigDict, Field, field_validator

from trackmpc.errors import InvalidParameterError, ScenarioError
from trackmpc.model.vehicle import Payload, VehicleParams
from trackmpc.scenario.specfile import StrictModel as _Strict

__all__ = ["PayloadSpec", "VehicleSpec", "build_vehicle"]


class PayloadSpec(_Strict):
    mass_kg: float = Field(
        0.0, ge=0, le=1000, description="payload mass (the paper: 0, 50, 100 kg)"
    )
    position_m: tuple[float, float, float] = Field(
        (0.0, 0.0, 0.45),
        description="payload centre of gravity in the body frame (x forward, "
        "y left, z up from the ground; each within +-5 m)",
    )

    @field_validator("position_m")
    @classmethod
    def _on_the_vehicle(cls, value: tuple[float, float, float]) -> tuple[float, float, float]:
        if not all(math.isfinite(v) and abs(v) <= 5.0 for v in value):
            raise ValueError("payload position must be three finite numbers within +-5 m")
        return value


class VehicleSpec(_Strict):
    """``vehicle`` / ``controller_vehicle``: VehicleParams fields to change (Table 1 defaults).

    The ranges are VehicleParams' own (errors name the field).
    """

    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)
    mass_kg: float | None = None
    track_gauge_m: float | None = None
    contact_length_m: float | None = None
    track_width_m: float | None = None
    cog_height_m: float | None = None
    sprocket_radius_m: float | None = None
    max_power_w: float | None = None
    rated_torque_nm: float | None = None
    length_m: float | None = None
    width_m: float | None = None
    height_m: float | None = None
    gnss_antenna_m: tuple[float, float, float] | None = None


def build_vehicle(spec: VehicleSpec, payload: Payload | None, field: str) -> VehicleParams:
    """The VehicleParams of a ``vehicle`` block carrying ``payload``; errors name ``field``."""
    try:
        changes = spec.model_dump(exclude_none=True)
        return (
            VehicleParams(**changes)
            if payload is None
            else VehicleParams(**changes, payload=payload)
        )
    except InvalidParameterError as exc:
        raise ScenarioError(f"field {field}: {exc}") from None
