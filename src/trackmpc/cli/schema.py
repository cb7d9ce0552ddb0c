"""``trackmpc schema``: the scenario reference, generated from the schema itself.

:func:`scenario_reference` walks the pydantic models of :mod:`trackmpc.scenario.spec` (every key of
every block, its type, default, unit and allowed range) and the parameter dataclasses behind
the free-form sub-blocks (terrain kinds, reference shapes, the kinematic plant's slip law, the
controllers' own ``params``), whose constraints describe themselves
(:mod:`trackmpc._validate`).  ``docs/scenario-reference.md`` is its output; a test keeps the two
equal, so the reference cannot fall behind the schema::

    trackmpc schema > docs/scenario-reference.md

Units come from the key's suffix (``_m``, ``_s``, ``_mps``, ...: the project's naming rule).
"""

from __future__ import annotations

import argparse
import dataclasses
import enum
import inspect
import math
import types
from collections.abc import Iterable, Sequence
from typing import Any, Literal, Union, get_args, get_origin

from pydantic import BaseModel
from pydantic.fields import FieldInfo

__all__ = ["register", "scenario_reference"]

#: Key suffix -> unit (longest suffixes first).
_UNITS = (
    ("_mps2", "m/s²"),
    ("_radps", "rad/s"),
    ("_per_m", "1/m"),
    ("_mps", "m/s"),
    ("_kgm2", "kg m²"),
    ("_kg", "kg"),
    ("_deg", "deg"),
    ("_rad", "rad"),
    ("_ms", "ms"),
    ("_nm", "N m"),
    ("_pa", "Pa"),
    ("_w", "W"),
    ("_m", "m"),
    ("_s", "s"),
)
_HEADER = ("key", "type", "default", "unit", "allowed", "meaning")


def _unit(key: str) -> str:
    return next((unit for suffix, unit in _UNITS if key.endswith(suffix)), "–")


def _value(value: Any) -> str:
    """A default as YAML would write it."""
    if value is None:
        return "null"
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, enum.Enum):
        return str(value.value)
    if isinstance(value, float):
        return ".inf" if value == math.inf else f"{value:g}"
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(_value(v) for v in value) + "]"
    if isinstance(value, dict):
        return "{" + ", ".join(f"{k}: {_value(v)}" for k, v in value.items()) + "}"
    return str(value)


def _type(annotation: Any) -> str:
    """A field's type in words."""
    origin, args = get_origin(annotation), get_args(annotation)
    if origin in (Union, types.UnionType):
        inner = [a for a in args if a is not type(None)]
        text = " or ".join(_type(a) for a in inner)
        return f"{text} or null" if len(inner) < len(args) else text
    if origin is Literal:
        return "text"
    if origin in (list, tuple):
        items = [a for a in args if a is not Ellipsis]
        if origin is tuple and items and len(items) == len(args):
            return "[" + ", ".join(_type(a) for a in items) + "]"
        return f"list of {_type(items[0]) if items else 'values'}"
    if origin is dict:
        return "mapping"
    if isinstance(annotation, type):
        if issubclass(annotation, BaseModel):
            return "mapping"
        if issubclass(annotation, enum.Enum):
            return "text"
        return {float: "number", int: "integer", str: "text", bool: "true/false"}.get(
            annotation, annotation.__name__
        )
    return str(annotation)


def _choices(annotation: Any) -> list[str]:
    origin, args = get_origin(annotation), get_args(annotation)
    if origin is Literal:
        return [str(a) for a in args]
    if origin in (Union, types.UnionType):
        return [c for a in args for c in _choices(a)]
    if isinstance(annotation, type) and issubclass(annotation, enum.Enum):
        return [str(m.value) for m in annotation]
    return []


def _allowed(info: FieldInfo) -> str:
    """The range or the choices of a pydantic field."""
    choices = _choices(info.annotation)
    if choices:
        return ", ".join(choices)
    bounds = []
    for m in info.metadata:
        for attr, op in (
            ("gt", ">"),
            ("ge", ">="),
            ("lt", "<"),
            ("le", "<="),
            ("min_length", "length >="),
        ):
            if getattr(m, attr, None) is not None:
                bounds.append(f"{op} {_value(getattr(m, attr))}")
    return ", ".join(bounds) or "–"


def _default(info: FieldInfo) -> str:
    if info.is_required():
        return "required"
    if info.default_factory is not None:
        made = info.default_factory()  # type: ignore[call-arg]
        return "{}" if isinstance(made, BaseModel) else _value(made)
    return _value(info.default)


def _table(rows: Iterable[Sequence[str]], header: Sequence[str] = _HEADER) -> list[str]:
    def cell(text: str) -> str:
        return str(text).replace("|", "\\|").replace("\n", " ")

    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(cell(c) for c in row) + " |" for row in rows]
    return lines + [""]


def _model_rows(
    model: type[BaseModel], prefix: str, presets: dict[str, Any] | None = None
) -> list[list[str]]:
    rows = []
    for key, info in model.model_fields.items():
        default = _default(info)
        if presets is not None and key in presets:
            default = f"null (preset: {presets[key]})"
        rows.append(
            [
                f"`{prefix}{key}`",
                _type(info.annotation),
                default,
                _unit(key),
                _allowed(info),
                info.description or "–",
            ]
        )
    return rows


_DATACLASS_TYPES = {
    "float": "number",
    "int": "integer",
    "bool": "true/false",
    "str": "text",
    "tuple[float, float]": "[number, number]",
    "tuple[float, float, float]": "[number, number, number]",
    "float | None": "number or null",
    "int | None": "integer or null",
}


def _numpydoc_parameters(cls: type) -> dict[str, str]:
    """The first sentence of each entry of a numpydoc "Parameters" section of ``cls``."""
    doc = inspect.getdoc(cls) or ""
    lines = doc.splitlines()
    try:
        start = (
            next(
                i
                for i, line in enumerate(lines[:-1])
                if line.strip() == "Parameters" and set(lines[i + 1].strip()) == {"-"}
            )
            + 2
        )
    except StopIteration:
        return {}
    out: dict[str, str] = {}
    names: list[str] = []
    text: list[str] = []

    def flush() -> None:
        words = " ".join(" ".join(text).split())
        sentence = words.split(". ")[0].rstrip(".")
        for name in names:
            out[name] = sentence

    for line in lines[start:]:
        if line and not line[0].isspace():
            if set(line.strip()) == {"-"}:  # the next section's underline: stop
                names.pop() if names else None
                break
            flush()
            names, text = [n.strip() for n in line.split(":")[0].split(",")], []
        elif line.strip():
            text.append(line.strip())
    flush()
    return {k: v for k, v in out.items() if v}


def _dataclass_rows(cls: type, prefix: str = "", skip: Iterable[str] = ()) -> list[list[str]]:
    """Rows of a Validated dataclass: each field's constraint describes what it allows, its
    numpydoc entry what it means."""
    from trackmpc._validate import Choice, constraint_of

    meaning: dict[str, str] = {}
    for base in reversed(cls.__mro__):  # a subclass's entry refines its base class's
        if dataclasses.is_dataclass(base):
            meaning.update(_numpydoc_parameters(base))
    rows = []
    for f in dataclasses.fields(cls):
        if f.name in skip or f.name.startswith("_") or not f.init:
            continue
        constraint = constraint_of(f)
        if f.default is not dataclasses.MISSING:
            default = _value(f.default)
        elif f.default_factory is not dataclasses.MISSING:
            default = "(nested settings)"
        else:
            default = "required"
        kind = "text" if isinstance(constraint, Choice) else _DATACLASS_TYPES.get(str(f.type), "–")
        rows.append(
            [
                f"`{prefix}{f.name}`",
                kind,
                default,
                _unit(f.name),
                constraint.describe() if constraint is not None else "–",
                meaning.get(f.name, "–"),
            ]
        )
    return rows


def _controller_presets() -> dict[str, str]:
    """The improved preset's value of each flat controller key (their defaults are null)."""
    from trackmpc.control.registry import nmpc_config
    from trackmpc.model.limits import InputLimits
    from trackmpc.scenario.controller_block import ControllerSpec

    config = nmpc_config("improved", {})
    limits = InputLimits()
    out = {
        "max_speed_mps": _value(limits.max_speed_mps),
        "max_increment_mps": _value(limits.max_increment_mps),
    }
    for key in ControllerSpec.model_fields:
        for owner, name in (
            (config, key),
            (config.ocp, key),
            (config.estimator, key.removeprefix("estimator_")),
        ):
            if (
                hasattr(owner, name)
                and key not in out
                and key not in ("variant", "params", "limits")
            ):
                out[key] = _value(getattr(owner, name))
    if out.get("deadline_s") == "null":
        out["deadline_s"] = "null = the control period"
    return out


def _terrain_section() -> list[str]:
    from trackmpc.scenario.course_blocks import TerrainSpec
    from trackmpc.terrain import PlaneTerrain, RandomTerrain
    from trackmpc.terrain.sinusoid import SinusoidComponent

    kinds = _choices(TerrainSpec.model_fields["kind"].annotation)
    lines = [
        "## `terrain`: its `kind` and that kind's keys",
        "",
        f"`kind`: one of {', '.join(kinds)} (default flat).  Changing `kind` in a file "
        "that `extends` another replaces the parent's whole `terrain` block.",
        "",
    ]
    rows: dict[str, list[list[str]]] = {
        "flat": [],
        "plane": _dataclass_rows(PlaneTerrain),
        "random": _dataclass_rows(RandomTerrain),
    }
    text = {
        "flat": "no keys: the ground z = 0.",
        "plane": "a plane z = slope_x x + slope_y y + height_m (slopes as rise over run).",
        "sinusoid": "`components`: a list of `[amplitude_m, wavelength_x_m, wavelength_y_m, "
        "phase_rad]`, one per sinusoid z = a sin(2 pi x / wx + 2 pi y / wy + phase) "
        "(`.inf`: constant along that axis); the items:",
        "random": "a smooth random field (Gaussian correlation, its own `seed`):",
        "grid": "heights on a regular grid: `path` (a .csv/.txt/.npy file, relative to the "
        "scenario file) or `heights` (a 2-D list), `origin_m` [x, y] of the first node "
        "(m), `spacing_m` (m, one number or [dx, dy]); bilinear between nodes.",
        "composite": "`parts`: a list of terrain blocks (each with its `kind`), summed.",
    }
    rows["sinusoid"] = _dataclass_rows(SinusoidComponent)
    for kind in kinds:
        lines += [f"### `kind: {kind}`", "", text.get(kind, "–"), ""]
        if rows.get(kind):
            lines += _table(rows[kind])
    return lines


def _shape_section() -> list[str]:
    from trackmpc.reference import ReferenceShape, shape_parameters

    rows = []
    for shape in ReferenceShape:
        params = shape_parameters(shape)
        rows.append(
            [
                f"`{shape.value}`",
                ", ".join(
                    f"`{n}`" + ("" if d is inspect.Parameter.empty else f" = {_value(d)}")
                    for n, d in params.items()
                ),
            ]
        )
    return [
        "### `reference.params` of each shape",
        "",
        "Lengths in m, angles in rad; a parameter without a default is required.",
        "",
        *_table(rows, ("shape", "params")),
    ]


def _plant_section() -> list[str]:
    from trackmpc.sim.plant_kinematic import HiddenSlipLaw
    from trackmpc.sim.soil import SOIL_PRESETS

    soils = ", ".join(
        f"`{name}` (c = {s.cohesion_pa / 1e3:g} kPa, phi = "
        f"{math.degrees(s.friction_angle_rad):.1f} deg, K = "
        f"{1e3 * s.shear_deformation_modulus_m:g} mm)"
        for name, s in SOIL_PRESETS.items()
    )
    return [
        "### `plant.slip`: the kinematic plant's hidden slip law",
        "",
        "Keys of `trackmpc.sim.plant_kinematic.HiddenSlipLaw` (kinematic plant only):",
        "",
        *_table(_dataclass_rows(HiddenSlipLaw, "slip.", skip=("patches",))),
        f"Soils of the dynamic plant (`plant.soil`): {soils}.  A soil the drives cannot "
        "skid-steer on (heavy clay) is refused when the run starts "
        "(`trackmpc.sim.plausibility`).",
        "",
    ]


def _controller_params_section() -> list[str]:
    from trackmpc.control.nmpc.presets import ControllerConfig
    from trackmpc.control.registry import controller_names
    from trackmpc.estimation.ekf import EkfConfig
    from trackmpc.estimation.lm import LMConfig

    names = controller_names()
    nmpc = ", ".join(f"`{n}`" for n, kind in names.items() if kind == "nmpc")
    others = [n for n, kind in names.items() if kind != "nmpc"]
    lines = [
        "### `controller.params`",
        "",
        f"For the NMPC presets ({nmpc}) `params` may set these fields of "
        "`trackmpc.control.nmpc.presets.ControllerConfig` (the nested OCP and estimator "
        "settings through the flat keys above):",
        "",
        *_table(_dataclass_rows(ControllerConfig, "params.", skip=("estimator", "screen", "ocp"))),
        "and `params.estimator_<field>` sets a field of the preset's slip estimator: of "
        "the LM window (`trackmpc.estimation.lm.LMConfig`, every preset but `adaptive`):",
        "",
        *_table(_dataclass_rows(LMConfig, "params.estimator_")),
        "or of the EKF of `adaptive` (`trackmpc.estimation.ekf.EkfConfig`):",
        "",
        *_table(_dataclass_rows(EkfConfig, "params.estimator_")),
    ]
    if others:
        lines += [
            "Other controllers (" + ", ".join(f"`{n}`" for n in others) + ") take the "
            "fields of their own configuration; the supervisor's flat keys above apply to "
            "them too.",
            "",
        ]
    return lines


def scenario_reference() -> str:
    """The Markdown reference of every scenario key (module docstring)."""
    from trackmpc.scenario.spec import Scenario

    lines = [
        "# Scenario reference",
        "",
        "Generated from the schema by `trackmpc schema` (do not edit by hand: "
        "`trackmpc schema > docs/scenario-reference.md`).  Every key is optional unless "
        "its default says *required*; an unknown key is an error that names the closest "
        "allowed one, and a key given twice in one mapping is an error.",
        "",
        "Merging (`extends`, and the overrides of campaigns and of `trackmpc.scenario.run`): "
        "mappings merge key by key, lists and scalars replace.  A block that comes in "
        "kinds is replaced, not merged, when the child changes its kind: `terrain.kind`, "
        "`plant.model`, `actuators.model`; `reference.waypoints` replaces a `shape` and "
        "its `params` (and a new `shape` the `waypoints` and old `params`); a new "
        "`controller.variant` keeps the common settings but not the old `params`.",
        "",
        "## Top level",
        "",
        *_table(_model_rows(Scenario, "")),
    ]
    for key, info in Scenario.model_fields.items():
        model = info.annotation
        if not (isinstance(model, type) and issubclass(model, BaseModel)):
            continue
        if key == "terrain":
            lines += _terrain_section()
            continue
        if key == "controller_vehicle":
            lines += [
                "## `controller_vehicle`",
                "",
                "The vehicle as the controller knows it: the same keys as `vehicle` "
                "(default: the `vehicle` block, without the payload).",
                "",
            ]
            continue
        lines += [f"## `{key}`", ""]
        if model.__doc__ and key in ("vehicle",):
            lines += [" ".join(model.__doc__.split()), ""]
        presets = _controller_presets() if key == "controller" else None
        rows = _vehicle_rows() if key == "vehicle" else _model_rows(model, f"{key}.", presets)
        lines += _table(rows)
        for sub, sub_info in model.model_fields.items():
            inner = [
                a
                for a in get_args(sub_info.annotation)
                if isinstance(a, type) and issubclass(a, BaseModel)
            ]
            if inner:
                lines += [f"### `{key}.{sub}[]`: each item", "", *_table(_model_rows(inner[0], ""))]
        if key == "reference":
            lines += _shape_section()
        elif key == "plant":
            lines += _plant_section()
        elif key == "controller":
            lines += _controller_params_section()
    return "\n".join(lines).rstrip() + "\n"


def _vehicle_rows() -> list[list[str]]:
    """The vehicle block: its keys are VehicleParams fields, with their Table 1 defaults."""
    from trackmpc.model.vehicle import VehicleParams
    from trackmpc.scenario.vehicle_blocks import VehicleSpec

    keys = {f"vehicle.{k}" for k in VehicleSpec.model_fields}
    return [row for row in _dataclass_rows(VehicleParams, "vehicle.") if row[0].strip("`") in keys]


def cmd_schema(args: argparse.Namespace) -> int:
    print(scenario_reference(), end="")
    return 0


def register(sub: argparse._SubParsersAction) -> None:
    """Add ``trackmpc schema`` to the parser."""
    c = sub.add_parser(
        "schema",
        help="print the scenario reference (every key, type, default, unit and range) as Markdown",
        description="Print the scenario reference, generated from the schema "
        "(docs/scenario-reference.md is a copy).",
    )
    c.set_defaults(func=cmd_schema)
