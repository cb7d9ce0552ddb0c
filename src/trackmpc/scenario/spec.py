"""Scenario files: a validated YAML description of one closed-loop experiment.

A scenario says what to drive (``reference``), where (``terrain``), with what (``payload``,
``vehicle``, ``plant``, ``sensors``, ``actuators``) and how (``controller``).  It is validated
once, at load time (pydantic): an unknown key, a wrong type or an out-of-range number is rejected
with a message naming the field, the value and what is allowed; inner code trusts the result.
Units are in the key names (``_m``, ``_s``, ``_kg``, ``_rad``, ``_mps``); positions are metres in
the scenario's x-y frame, which ``site_azimuth_deg`` places in the global (east-north) frame::

    name: my-run
    extends: paper-sim                # a built-in name or a path; this file overrides it
    reference: {shape: orchard_rows, params: {n_rows: 3}, speed_mps: 0.4}
    payload: {mass_kg: 50}
    controller: {variant: improved, horizon_steps: 12}

``extends`` (and ``overrides``) merge mappings key by key; lists and scalars replace.  Every key
with its type, default, unit and range: ``trackmpc schema`` (a copy is
``docs/scenario-reference.md``).  This module holds :class:`Scenario`, :func:`load_scenario`,
:func:`merge_specs` and :func:`build`; the blocks' models are in
:mod:`~trackmpc.scenario.course_blocks`, :mod:`~trackmpc.scenario.vehicle_blocks`,
:mod:`~trackmpc.scenario.controller_block` and :mod:`~trackmpc.scenario.simulator_blocks`.
"""

from __future__ import annotations

import copy
import json
import os
from pathlib import Path
from typing import Any

from pydantic import Field, ValidationError

from trackmpc.errors import ScenarioError
from trackmpc.model.vehicle import Payload
from trackmpc.reference.feasibility import reference_findings, speed_limit_finding
from trackmpc.scenario.controller_block import ControllerSpec, build_limits, controller_choice
from trackmpc.scenario.course_blocks import (  # MAX_EXTENT_M: importable here as before
    MAX_EXTENT_M,  # noqa: F401
    ReferenceSpec,
    StartSpec,
    TerrainSpec,
    build_reference,
    build_terrain,
)
from trackmpc.scenario.simulator_blocks import (
    ActuatorsSpec,
    PlantSpec,
    SensorsSpec,
    build_actuators,
    build_plant,
    build_sensors,
)
from trackmpc.scenario.specfile import StrictModel as _Strict
from trackmpc.scenario.specfile import (  # parse_yaml: importable here as before
    builtin_specs,
    format_validation_error,
    parse_yaml,  # noqa: F401
    read_spec,
    unknown_key_message,
)
from trackmpc.scenario.vehicle_blocks import PayloadSpec, VehicleSpec, build_vehicle
from trackmpc.sim.setup import SimulationSetup

__all__ = [
    "Scenario",
    "build",
    "builtin_scenarios",
    "load_scenario",
    "merge_specs",
]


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
    site_azimuth_deg: float = Field(
        0.0,
        ge=-180.0,
        le=180.0,
        description="direction of the scenario's x axis in the global frame {XOY} the GNSS "
        "reports in (east-north), counter-clockwise from east -- not a compass bearing (a "
        "bearing b clockwise from north is 90 - b here). The global_* metrics take the position "
        "error's components in that frame, this project's reading of the paper's tracking error "
        "E = S_r - S (Sec. 2.3) and of its field tables. The simulated GNSS errors are "
        "statistically the same along every horizontal axis (the model's assumption), so nothing "
        "but those metrics depends on it",
    )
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
def build(scenario: Scenario) -> SimulationSetup:
    """Build terrain, reference, plant, sensors, actuators and the controller choice."""
    payload = Payload(mass_kg=scenario.payload.mass_kg, position_m=scenario.payload.position_m)
    vehicle = build_vehicle(scenario.vehicle, payload, "vehicle")
    # the controller knows the nominal vehicle (the vehicle block) unless told otherwise, and
    # never the payload
    known = scenario.vehicle.model_dump(exclude_none=True)
    known.update(scenario.controller_vehicle.model_dump(exclude_none=True))
    controller_vehicle = build_vehicle(VehicleSpec(**known), None, "controller_vehicle")
    terrain = build_terrain(scenario.terrain)
    reference = build_reference(scenario.reference, terrain, controller_vehicle)
    plant = build_plant(scenario.plant, vehicle, terrain)
    actuators = build_actuators(scenario.actuators)
    limits = build_limits(scenario.controller, controller_vehicle, reference)
    too_fast = speed_limit_finding(reference, limits.max_speed_mps)
    if too_fast is not None:
        raise ScenarioError(
            f"field reference.speed_mps = {scenario.reference.speed_mps!r}: {too_fast}"
        )
    findings = reference_findings(
        reference,
        track_gauge_m=controller_vehicle.track_gauge_m,
        max_speed_mps=limits.max_speed_mps,
        waypoints=scenario.reference.waypoints,
    )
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
        site_azimuth_deg=scenario.site_azimuth_deg,
        spec=json.loads(scenario.model_dump_json()),
        description=scenario.description,
        warnings=tuple(findings),
    )
