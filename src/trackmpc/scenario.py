"""Scenario files: a validated YAML description of one closed-loop experiment.

A scenario says what to drive (``reference``), where (``terrain``), with what (``payload``,
``plant``, ``sensors``, ``actuators``) and how (``controller``).  It is validated once, at load
time (pydantic): an unknown key, a wrong type or an out-of-range number is rejected with a
message naming the field, the value and what is allowed.  Inner code trusts the result.

Schema (every key optional except where noted; units in the names).  The full reference --
every key of every block with its type, default, unit and range -- is generated from the models
below: ``trackmpc schema`` prints it, ``docs/scenario-reference.md`` holds a copy::

    name: my-run                      # default for a file: its stem (my-run.yaml -> my-run)
    description: free text
    extends: paper-sim                # a built-in name or a path; this file overrides it
    duration_s: 120                   # default: the reference's duration + 3 s
    seed: 7                           # noise and random terrain (numpy SeedSequence)
    reference:
      shape: orchard_rows             # or waypoints: [[x, y], [x, y, z], ...] (metres)
      params: {n_rows: 3, row_length_m: 12, row_spacing_m: 3}
      speed_mps: 0.4
      smoothing: 0.0                  # spline smoothing of waypoints (m^2)
      max_lateral_accel_mps2: null    # slow down in tight curves
      origin_m: [0, 0]
      heading_rad: 0
    terrain: {kind: sinusoid, components: [[0.1, 8.0, .inf, 0.0]]}
                                      # kinds: flat, plane, sinusoid, random, grid, iso8608,
                                      # ruts, composite (trackmpc.terrain.terrain_from_spec)
    payload: {mass_kg: 50, position_m: [0.0, 0.0, 0.45]}
    vehicle: {gnss_antenna_m: [0, 0, 1.0]}   # VehicleParams fields of the true vehicle
    controller_vehicle: {mass_kg: 220}       # what the controller is told, if it differs
    plant: {model: dynamic, soil: compacted_orchard, soil_variation: {sigma: 0.25}}
    sensors: {position_sigma_m: 0.01, heading_sigma_deg: 0.2, noise: true, latency_s: 0.05,
              faults: [{kind: gnss_dropout, t_start_s: 20, duration_s: 5}]}
    actuators: {model: first_order, time_constant_s: 0.15, transport_delay_s: 0.005}
                                      # plant / sensors / actuators: trackmpc.scenario_blocks
    controller:
      variant: improved               # any controller of `trackmpc controllers`, or module:Class
      params: {}                      # that controller's own parameters
      limits: table2 | derived        # Table 2 values or Eqs. 23-25 from the vehicle
      horizon_steps: 12               # ... and the other common settings (trackmpc schema)
    start: {offset_m: [0, 0], heading_offset_rad: 0}

Merging with ``extends`` (and ``overrides``): mappings merge key by key, lists and scalars
replace.  Blocks that come in kinds are replaced, not merged, when the child changes the kind:
a ``terrain`` with another ``kind``, a ``plant`` with another ``model`` or an ``actuators``
block with another ``model`` replaces the parent's block (the parent's parameters of the old
kind would not fit); giving ``waypoints`` drops the base's ``shape``/``params``, giving another
``shape`` drops its ``waypoints`` and ``params``; a ``controller`` with another ``variant``
keeps the parent's common settings (limits, supervisor and NMPC keys) but not its ``params``.

Errors: an unknown key is answered with the closest allowed one (``controller.Np`` -> "did you
mean 'horizon_steps'?"; the paper's symbols Np, Nc, Q, R, S are known), a missing key by its
name, a key given twice in one mapping is an error (:func:`trackmpc.specfile.parse_yaml`).
"""

from __future__ import annotations

import copy
import json
import math
import os
from pathlib import Path
from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator, model_validator

from trackmpc.control.controller import (
    AttitudeSource,
    InitialGuess,
    InputReference,
    PredictionModel,
)
from trackmpc.control.ocp import SolverKind
from trackmpc.errors import InvalidParameterError, ScenarioError
from trackmpc.limits import InputLimits, derive_limits
from trackmpc.reference import Reference, ReferenceShape, reference_from_shape
from trackmpc.registry import ControllerChoice, resolve
from trackmpc.scenario_blocks import (
    ActuatorsSpec,
    CanopySpec,
    FaultSpec,
    PatchSpec,
    PlantSpec,
    SensorsSpec,
    SoilVariationSpec,
    ZoneSpec,
    build_actuators,
    build_plant,
    build_sensors,
)
from trackmpc.sim.setup import SimulationSetup
from trackmpc.specfile import StrictModel as _Strict
from trackmpc.specfile import (  # parse_yaml: importable here as before
    builtin_specs,
    format_validation_error,
    parse_yaml,  # noqa: F401
    read_spec,
    unknown_key_message,
)
from trackmpc.terrain import Terrain, terrain_from_spec
from trackmpc.vehicle import Payload, VehicleParams

__all__ = [
    "ActuatorsSpec",
    "CanopySpec",
    "FaultSpec",
    "PatchSpec",
    "PlantSpec",
    "Scenario",
    "ScenarioError",
    "SensorsSpec",
    "SimulationSetup",
    "SoilVariationSpec",
    "ZoneSpec",
    "build",
    "builtin_scenarios",
    "controller_choice",
    "load_scenario",
    "merge_specs",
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


class ControllerSpec(_Strict):
    """The ``controller`` block: which controller and its settings.

    ``variant`` is any registered controller (``trackmpc controllers``) or ``module:Class``;
    ``params`` are that controller's own parameters; the flat keys below are common settings:
    the limits and the supervisor's keys apply to every controller, the NMPC keys to the NMPC
    presets (also when ``compare`` runs them on this scenario).
    """

    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)
    variant: str = Field(
        "improved",
        description="the controller: an NMPC preset, a baseline, an entry point or module:Class",
    )
    params: dict[str, Any] = Field(
        default_factory=dict, description="that controller's own parameters (table below)"
    )
    limits: Literal["table2", "derived"] = Field(
        "table2",
        description="table2: Table 2's 0.6 m/s and 0.1 m/s per step; derived: Eqs. "
        "23-25 from the vehicle",
    )
    max_speed_mps: float | None = Field(
        None, gt=0, description="track speed limit (null: from limits)"
    )
    max_increment_mps: float | None = Field(
        None,
        gt=0,
        description="largest change of a track speed command per step (null: from limits)",
    )
    horizon_steps: int | None = Field(
        None, ge=1, le=100, description="prediction horizon Np (Eq. 11)"
    )
    control_steps: int | None = Field(None, ge=1, le=100, description="control horizon Nc")
    q_weights: tuple[float, float, float] | None = Field(
        None, description="diag(Q): weights of the x, y, heading errors (Table 2); each >= 0"
    )
    r_weights: tuple[float, float] | None = Field(
        None, description="diag(R): weights of the track speeds against their reference; each >= 0"
    )
    s_weights: tuple[float, float] | None = Field(
        None, description="diag(S): weights of the track speed increments; each >= 0"
    )
    solver: SolverKind | None = Field(None, description="how the OCP is solved")
    model: PredictionModel | None = Field(
        None, description="prediction model: planar (Eq. 3) or terrain-aware (Eq. 4)"
    )
    attitude: AttitudeSource | None = Field(
        None,
        description="roll and pitch in the prediction: measured now, or previewed along "
        "the reference",
    )
    slip_estimation: bool | None = Field(
        None, description="estimate k1..k6 online by Levenberg-Marquardt (Sec. 2.2)"
    )
    input_reference: InputReference | None = Field(
        None,
        description="what R pulls the inputs towards: zero (the paper's conventional "
        "NMPC), straight, the curvature feed-forward (Eqs. 7-10) or its "
        "slip-aware form",
    )
    initial_guess: InitialGuess | None = Field(
        None, description="OCP initial guess: the shifted previous plan or the feed-forward"
    )
    sideslip_compensation: bool | None = Field(
        None, description="subtract the estimated crab angle from the heading reference"
    )
    estimator_prior_weight: float | None = Field(
        None, ge=0, description="random-walk prior of the LM estimator (0: exactly the paper's)"
    )
    estimator_window_samples: int | None = Field(
        None, ge=3, le=500, description="LM window length (samples)"
    )
    deadline_s: float | None = Field(
        None, gt=0, description="step deadline (null: the control period)"
    )
    dead_reckoning_limit_s: float | None = Field(
        None,
        ge=0,
        description="how long to dead-reckon through a sensor outage before a controlled stop",
    )
    fallback_limit_s: float | None = Field(
        None, ge=0, description="how long solver fallbacks may act before a controlled stop"
    )
    resync_distance_m: float | None = Field(
        None,
        gt=0,
        description="re-sync the reference clock when the vehicle is this far behind or off it",
    )

    @field_validator("variant")
    @classmethod
    def _known_variant(cls, value: str) -> str:
        try:
            resolve(value)
        except InvalidParameterError as exc:
            raise ValueError(str(exc)) from None
        return value

    @field_validator("q_weights", "r_weights", "s_weights")
    @classmethod
    def _non_negative(cls, value: tuple[float, ...] | None) -> tuple[float, ...] | None:
        if value is not None and any(v < 0 or not math.isfinite(v) for v in value):
            raise ValueError("weights must be finite numbers >= 0")
        return value

    def common(self) -> dict[str, Any]:
        """The flat settings given (not the limits, which the setup carries), as parameters."""
        skip = {"variant", "params", "limits", "max_speed_mps", "max_increment_mps"}
        return {k: v for k, v in self.model_dump(exclude_none=True).items() if k not in skip}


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


class StartSpec(_Strict):
    offset_m: tuple[float, float] = Field(
        (0.0, 0.0), description="start position relative to the reference's start (m)"
    )
    heading_offset_rad: float = Field(
        0.0, ge=-math.pi, le=math.pi, description="start heading relative to the reference's"
    )


class Scenario(_Strict):
    """A validated scenario (see the module docstring)."""

    name: str = Field(
        min_length=1,
        description="names the runs and their files; a file without one is named after its stem",
    )
    description: str = Field("", description="free text; trackmpc scenarios lists its first line")
    extends: str | None = Field(
        None,
        description="a built-in name or a YAML path (relative to "
        "this file) that this file overrides",
    )
    duration_s: float | None = Field(
        None, gt=0, le=86400, description="simulated time (null: the reference's duration + 3 s)"
    )
    seed: int = Field(0, ge=0, description="noise seed (numpy SeedSequence)")
    reference: ReferenceSpec
    terrain: TerrainSpec = Field(default_factory=TerrainSpec)
    payload: PayloadSpec = Field(default_factory=PayloadSpec)
    vehicle: VehicleSpec = Field(default_factory=VehicleSpec)
    controller_vehicle: VehicleSpec = Field(default_factory=VehicleSpec)
    plant: PlantSpec = Field(default_factory=PlantSpec)
    sensors: SensorsSpec = Field(default_factory=SensorsSpec)
    actuators: ActuatorsSpec = Field(default_factory=ActuatorsSpec)
    controller: ControllerSpec = Field(default_factory=ControllerSpec)
    start: StartSpec = Field(default_factory=StartSpec)

    def with_overrides(self, overrides: dict[str, Any]) -> Scenario:
        """A new scenario with ``overrides`` merged in (same rules as ``extends``)."""
        merged = merge_specs(self.model_dump(exclude_none=True), overrides)
        return _validate(merged, self.name)


# -- loading -------------------------------------------------------------------------------
def builtin_scenarios() -> dict[str, str]:
    """Built-in scenario names and their one-line descriptions."""
    return builtin_specs("scenarios")


def _read(
    source: str | os.PathLike[str], base_dir: Path | None
) -> tuple[dict[str, Any], Path | None]:
    """The raw mapping of a built-in name or a YAML path, and the folder it came from."""
    return read_spec(
        source,
        kind="scenario",
        folder="scenarios",
        error=ScenarioError,
        mapping_hint="YAML mapping of the top-level keys (name, reference, terrain, ...)",
        base_dir=base_dir,
    )


#: Blocks that are tagged unions: the tag key, and what a change of tag keeps of the base block
#: (None: nothing -- the child's block replaces the base's).
_TAGGED_BLOCKS: dict[str, tuple[str, tuple[str, ...] | None]] = {
    "terrain": ("kind", None),
    "plant": ("model", None),
    "actuators": ("model", None),
    # a new controller keeps the common settings (limits, supervisor, NMPC) but not the old
    # controller's own ``params``
    "controller": ("variant", ("params",)),
}


def merge_specs(base: dict[str, Any], override: dict[str, Any]) -> dict[str, Any]:
    """Deep merge: mappings key by key, lists and scalars replace (see the module docstring).

    Tagged blocks (``terrain.kind``, ``plant.model``, ``actuators.model``, ``controller.variant``,
    ``reference.shape``/``waypoints``): when the override changes the tag, the base block's
    parameters of the old kind do not carry over.
    """
    out = copy.deepcopy(base)
    for key, value in override.items():
        old = out.get(key)
        if key == "reference" and isinstance(value, dict) and isinstance(old, dict):
            ref = dict(old)
            if "waypoints" in value:
                ref.pop("shape", None)
                ref.pop("params", None)
            if "shape" in value:
                ref.pop("waypoints", None)
                if value.get("shape") != ref.get("shape"):
                    ref.pop("params", None)  # another shape's parameters do not carry over
            out[key] = merge_specs(ref, value)
        elif (
            key in _TAGGED_BLOCKS
            and isinstance(value, dict)
            and isinstance(old, dict)
            and _TAGGED_BLOCKS[key][0] in value
            and value[_TAGGED_BLOCKS[key][0]]
            != old.get(_TAGGED_BLOCKS[key][0], value[_TAGGED_BLOCKS[key][0]])
        ):
            dropped = _TAGGED_BLOCKS[key][1]
            kept = {} if dropped is None else {k: v for k, v in old.items() if k not in dropped}
            out[key] = merge_specs(kept, value)
        elif isinstance(value, dict) and isinstance(old, dict):
            out[key] = merge_specs(old, value)
        else:
            out[key] = copy.deepcopy(value)
    return out


def _resolve(
    source: str | os.PathLike[str], base_dir: Path | None, seen: tuple[str, ...]
) -> tuple[dict[str, Any], Path | None]:
    data, folder = _read(source, base_dir)
    if folder is not None and "name" not in data:
        # a file without a name is named after itself, never after the scenario it extends
        # (whose output files would then collide with its own)
        data = {"name": Path(str(source)).stem, **data}
    parent = data.get("extends")
    if parent is None:
        return data, folder
    if not isinstance(parent, str):
        raise ScenarioError(
            f"field extends = {parent!r} is not allowed: it must be a scenario name or a path"
        )
    key = str(parent)
    if key in seen:
        raise ScenarioError(f"scenario {source!r}: 'extends' forms a cycle through {key!r}")
    base, _ = _resolve(parent, folder, seen + (key,))
    child = dict(data)
    merged = merge_specs(base, child)
    merged["extends"] = parent
    return merged, folder


#: Keys a user may know from the paper (its symbols) -> the scenario's names for them.
_PAPER_NAMES = {
    "Np": "horizon_steps",
    "N_p": "horizon_steps",
    "Nc": "control_steps",
    "N_c": "control_steps",
    "Q": "q_weights",
    "R": "r_weights",
    "S": "s_weights",
}


def _validate(data: dict[str, Any], name: str) -> Scenario:
    try:
        return Scenario.model_validate(data)
    except ValidationError as exc:
        raise ScenarioError(
            format_validation_error(
                exc,
                f"scenario {name!r}",
                unknown_field=lambda loc: (
                    unknown_key_message(Scenario, loc, _PAPER_NAMES) + "; see trackmpc schema"
                ),
            )
        ) from None


def load_scenario(
    source: str | os.PathLike[str], overrides: dict[str, Any] | None = None
) -> Scenario:
    """Load, merge (``extends``) and validate a scenario by built-in name or YAML path.

    Relative paths inside the file (``extends``, grid terrain ``path``) are resolved against the
    file's folder.
    """
    data, folder = _resolve(source, None, (str(source),))
    if overrides:
        data = merge_specs(data, overrides)
    terrain = data.get("terrain")
    if folder is not None and isinstance(terrain, dict) and "path" in terrain:
        path = Path(str(terrain["path"]))
        if not path.is_absolute():
            terrain = dict(terrain, path=str(folder / path))
            data = dict(data, terrain=terrain)
    return _validate(data, str(data.get("name", source)))


# -- building the simulation ---------------------------------------------------------------------
def _build_terrain(spec: TerrainSpec) -> Terrain:
    params = {k: v for k, v in (spec.model_extra or {}).items()}
    try:
        return terrain_from_spec(spec.kind, **params)
    except ValueError as exc:
        raise ScenarioError(f"field terrain: {exc}") from None


def _build_reference(spec: ReferenceSpec, terrain: Terrain, vehicle: VehicleParams) -> Reference:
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


def _limits(spec: ControllerSpec, vehicle: VehicleParams, reference: Reference) -> InputLimits:
    base = InputLimits()
    if spec.limits == "derived":
        kappa = float(abs(reference.curvature_per_m).max())
        radius = 1.0 / kappa if kappa > 1e-6 else math.inf
        base = derive_limits(vehicle, float(reference.speed_mps.max()), radius).limits
    try:
        return InputLimits(
            max_speed_mps=spec.max_speed_mps or base.max_speed_mps,
            max_increment_mps=spec.max_increment_mps or base.max_increment_mps,
        )
    except ValueError as exc:
        raise ScenarioError(f"field controller.limits: {exc}") from None


def controller_choice(spec: ControllerSpec) -> ControllerChoice:
    """The scenario's own controller: its ``variant`` with the common settings its kind takes
    and its ``params``."""
    from trackmpc.registry import common_params

    return ControllerChoice(
        name=spec.variant, params={**common_params(spec.variant, spec.common()), **spec.params}
    )


def _vehicle(spec: VehicleSpec, payload: Payload | None, field: str) -> VehicleParams:
    try:
        changes = spec.model_dump(exclude_none=True)
        return (
            VehicleParams(**changes)
            if payload is None
            else VehicleParams(**changes, payload=payload)
        )
    except InvalidParameterError as exc:
        raise ScenarioError(f"field {field}: {exc}") from None


def build(scenario: Scenario) -> SimulationSetup:
    """Build terrain, reference, plant, sensors, actuators and the controller choice."""
    payload = Payload(mass_kg=scenario.payload.mass_kg, position_m=scenario.payload.position_m)
    vehicle = _vehicle(scenario.vehicle, payload, "vehicle")
    # the controller knows the nominal vehicle (the vehicle block) unless told otherwise, and
    # never the payload
    known = scenario.vehicle.model_dump(exclude_none=True)
    known.update(scenario.controller_vehicle.model_dump(exclude_none=True))
    controller_vehicle = _vehicle(VehicleSpec(**known), None, "controller_vehicle")
    terrain = _build_terrain(scenario.terrain)
    reference = _build_reference(scenario.reference, terrain, controller_vehicle)
    plant = build_plant(scenario.plant, vehicle, terrain)
    actuators = build_actuators(scenario.actuators)
    limits = _limits(scenario.controller, controller_vehicle, reference)
    choice = controller_choice(scenario.controller)
    duration = (
        scenario.duration_s if scenario.duration_s is not None else reference.duration_s + 3.0
    )
    s0 = reference.sample(reference.start_time_s)
    start = (
        float(s0.x_m) + scenario.start.offset_m[0],
        float(s0.y_m) + scenario.start.offset_m[1],
        float(s0.theta_rad) + scenario.start.heading_offset_rad,
    )
    return SimulationSetup(
        name=scenario.name,
        seed=scenario.seed,
        vehicle=vehicle,
        controller_vehicle=controller_vehicle,
        terrain=terrain,
        reference=reference,
        plant=plant,
        actuators=actuators,
        sensors=build_sensors(scenario.sensors),
        duration_s=float(duration),
        start_pose=start,
        limits=limits,
        controller=choice,
        controller_common=scenario.controller.common(),
        spec=json.loads(scenario.model_dump_json()),
        description=scenario.description,
    )
