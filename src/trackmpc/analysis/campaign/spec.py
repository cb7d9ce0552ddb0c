"""Campaign specs: the validated description of the runs of a campaign.

A campaign spec (YAML) names scenarios, a grid over scenario fields, controller variants and a
number of noise seeds; :func:`trackmpc.analysis.campaign.expansion.expand` turns it into runs::

    name: paper-question                  # required
    description: free text
    scenarios: [field-50kg, my/scenario.yaml]   # built-in names or paths (relative: to this file)
    grid:                                 # optional; dotted paths into the scenario's mappings
      payload.mass_kg: [0, 50, 100]
      plant.soil: [compacted_orchard, lete_sand]
    variants: [conventional, improved]    # any controllers of `trackmpc controllers`
    seeds: 20                             # or {count: 20, base: 12345} (base defaults to 0)
    duration_s: 15                        # optional: shorter runs than the scenarios' (s)
    overrides: {sensors: {position_sigma_m: 0.02}}   # optional, merged into every run
    baseline: conventional                # optional: the reference variant of the statistics

Grid keys are dotted paths into mappings only (lists are replaced wholesale, so give a whole list
as its key's value).  A spec is loaded by :func:`load_campaign` (a built-in name, a YAML path or
a mapping); every error is one :class:`~trackmpc.errors.CampaignError` naming the field, the
value and what is allowed.
"""

from __future__ import annotations

import itertools
import json
import math
import types
from collections.abc import Mapping
from pathlib import Path
from typing import Any, Union, get_args, get_origin

import numpy as np
from pydantic import (
    BaseModel,
    Field,
    PrivateAttr,
    ValidationError,
    field_validator,
    model_validator,
)

from trackmpc.control.registry import controller_names, unknown_controllers
from trackmpc.errors import CampaignError
from trackmpc.scenario.spec import Scenario
from trackmpc.scenario.specfile import (
    StrictModel,
    builtin_specs,
    format_validation_error,
    read_spec,
)

__all__ = ["CampaignSpec", "SeedsSpec", "builtin_campaigns", "load_campaign"]

#: Package folder of the built-in campaigns.
_FOLDER = "campaigns"
#: Keys the campaign itself sets for every run.
_RESERVED = {
    "name": "the campaign keeps each scenario's name",
    "extends": "list the scenario (or a file extending it) under 'scenarios' instead",
    "seed": "the campaign sets each run's seed from 'seeds'",
    "controller.variant": "list the controller presets under 'variants'",
}


class SeedsSpec(StrictModel):
    """Number of noise seeds per (scenario, grid point) and the base entropy of their derivation."""

    count: int = Field(ge=1, le=1_000_000)
    base: int = Field(0, ge=0)


def _canonical(value: Any) -> Any:
    """A JSON-ready normal form: integral floats become ints (so 50 and 50.0 hash alike)."""
    if value is None or isinstance(value, (bool, str)):
        return value
    if isinstance(value, (int, np.integer)):
        return int(value)
    if isinstance(value, (float, np.floating)):
        f = float(value)
        return int(f) if f.is_integer() and abs(f) < 2**53 else f
    if isinstance(value, Mapping):
        return {str(k): _canonical(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_canonical(v) for v in value]
    return str(value)


def _canonical_json(value: Any) -> str:
    return json.dumps(_canonical(value), sort_keys=True, separators=(",", ":"))


def _field_kind(annotation: Any) -> tuple[str, Any]:
    """("model", cls) | ("mapping", None) | ("list", None) | ("value", None) of an annotation."""
    origin = get_origin(annotation)
    if origin in (Union, types.UnionType):
        kinds = [_field_kind(a) for a in get_args(annotation) if a is not type(None)]
        for kind in kinds:
            if kind[0] != "value":
                return kind
        return ("value", None)
    if isinstance(annotation, type) and issubclass(annotation, BaseModel):
        return ("model", annotation)
    if origin is dict or annotation is dict or origin is Mapping:
        return ("mapping", None)
    if origin in (list, tuple) or annotation in (list, tuple):
        return ("list", None)
    return ("value", None)


def _check_path(key: str, where: str) -> tuple[str, Any]:
    """Check a dotted scenario path; return the kind of field it ends at (see _field_kind)."""
    if not isinstance(key, str) or not key:
        raise ValueError(
            f"{where} key {key!r} is not allowed: keys are dotted scenario paths "
            "such as 'payload.mass_kg'"
        )
    parts = key.split(".")
    for i, part in enumerate(parts):
        prefix = ".".join(parts[:i])
        if part == "":
            raise ValueError(f"{where} key {key!r} is not allowed: empty path component")
        if part.lstrip("-").isdigit():
            raise ValueError(
                f"{where} key {key!r} is not allowed: {part!r} indexes into the list "
                f"{prefix!r}; dotted paths go into mappings only, because lists inside scenarios "
                f"are replaced wholesale when merging: give the whole list as the value of "
                f"{prefix!r}"
            )
    kind: tuple[str, Any] = ("model", Scenario)
    for i, part in enumerate(parts):
        prefix = ".".join(parts[:i])
        if kind[0] == "mapping":
            return ("mapping", None)  # free-form mapping (reference.params, plant.slip, ...)
        if kind[0] == "list":
            raise ValueError(
                f"{where} key {key!r} is not allowed: {prefix!r} is a list, replaced "
                f"wholesale when merging; give the whole list as the value of "
                f"{prefix!r}"
            )
        if kind[0] == "value":
            raise ValueError(
                f"{where} key {key!r} is not allowed: {prefix!r} is a single value "
                f"with no field {part!r}"
            )
        model: type[BaseModel] = kind[1]
        if part not in model.model_fields:
            if model.model_config.get("extra") == "allow":
                return ("mapping", None)  # e.g. terrain parameters, checked when built
            where_in = f"'{prefix}'" if prefix else "a scenario"
            raise ValueError(
                f"{where} key {key!r} is not allowed: {part!r} is not a field of "
                f"{where_in}; allowed: {', '.join(model.model_fields)}"
            )
        kind = _field_kind(model.model_fields[part].annotation)
    reason = _RESERVED.get(key)
    if reason is not None:
        raise ValueError(f"{where} key {key!r} is not allowed: {reason}")
    return kind


def _check_overrides(mapping: Mapping[str, Any], prefix: str = "") -> None:
    for key, value in mapping.items():
        if not isinstance(key, str):
            # a ValueError, not a TypeError: pydantic reports ValueErrors as validation errors
            message = f"overrides key {key!r} is not allowed: keys are field names"
            raise ValueError(message)
        path = f"{prefix}.{key}" if prefix else key
        if path == "duration_s":
            raise ValueError(
                "overrides key 'duration_s' is not allowed: give the campaign's "
                "top-level 'duration_s' instead"
            )
        kind = _check_path(path, "overrides")
        if isinstance(value, Mapping) and kind[0] == "model":
            _check_overrides(value, path)
        if path == "controller" and isinstance(value, Mapping) and "variant" in value:
            raise ValueError(
                f"overrides key 'controller.variant' is not allowed: "
                f"{_RESERVED['controller.variant']}"
            )


def _listed_once(value: list[str], what: str) -> list[str]:
    """``value`` unchanged, or ValueError naming the entries listed more than once."""
    dup = sorted({v for v in value if value.count(v) > 1})
    if dup:
        raise ValueError(f"{what} {dup} are listed more than once")
    return value


class CampaignSpec(StrictModel):
    """A validated campaign (see the module docstring for the schema)."""

    name: str = Field(min_length=1)
    description: str = ""
    scenarios: list[str] = Field(min_length=1)
    grid: dict[str, list[Any]] = Field(default_factory=dict)
    variants: list[str] = Field(min_length=1)
    seeds: SeedsSpec
    duration_s: float | None = Field(None, gt=0, le=86400)
    overrides: dict[str, Any] = Field(default_factory=dict)
    baseline: str | None = None
    _base_dir: str | None = PrivateAttr(default=None)

    @field_validator("seeds", mode="before")
    @classmethod
    def _seed_count(cls, value: Any) -> Any:
        if isinstance(value, int) and not isinstance(value, bool):
            return {"count": value}
        return value

    @field_validator("scenarios")
    @classmethod
    def _unique_scenarios(cls, value: list[str]) -> list[str]:
        if any(not s.strip() for s in value):
            raise ValueError("scenario entries must be built-in names or paths, not empty")
        return _listed_once(value, "scenarios")

    @field_validator("variants")
    @classmethod
    def _known_variants(cls, value: list[str]) -> list[str]:
        unknown = unknown_controllers(value)
        if unknown:
            raise ValueError(
                f"variant(s) {', '.join(map(repr, unknown))} not known: choose from "
                f"{', '.join(controller_names())} or give module:Class"
            )
        return _listed_once(value, "variants")

    @field_validator("grid")
    @classmethod
    def _valid_grid(cls, value: dict[str, list[Any]]) -> dict[str, list[Any]]:
        keys = list(value)
        for key, values in value.items():
            kind = _check_path(key, "grid")
            if not values:
                raise ValueError(f"grid key {key!r} has no values: give at least one")
            seen = [_canonical_json(v) for v in values]
            dup = sorted({s for s in seen if seen.count(s) > 1})
            if dup:
                raise ValueError(
                    f"grid key {key!r} lists the value(s) {', '.join(dup)} more "
                    "than once (each grid point must be distinct)"
                )
            if key == "controller" and any(
                isinstance(v, Mapping) and "variant" in v for v in values
            ):
                raise ValueError(
                    f"grid key 'controller' is not allowed to set 'variant': "
                    f"{_RESERVED['controller.variant']}"
                )
            if kind[0] == "model" and any(not isinstance(v, Mapping) for v in values):
                raise ValueError(
                    f"grid key {key!r} is a section of the scenario: its values "
                    "must be mappings (or use a dotted path to one of its fields)"
                )
        for a, b in itertools.permutations(keys, 2):
            if b.startswith(a + "."):
                raise ValueError(f"grid keys {a!r} and {b!r} overlap: one contains the other")
        return value

    @field_validator("overrides")
    @classmethod
    def _valid_overrides(cls, value: dict[str, Any]) -> dict[str, Any]:
        _check_overrides(value)
        return value

    @model_validator(mode="after")
    def _consistent(self) -> CampaignSpec:
        if self.duration_s is not None and "duration_s" in self.grid:
            raise ValueError(
                "'duration_s' is given both at the top level and as a grid key: give one"
            )
        if self.baseline is not None and self.baseline not in self.variants:
            raise ValueError(
                f"baseline {self.baseline!r} is not one of the variants "
                f"({', '.join(self.variants)})"
            )
        return self

    @property
    def baseline_variant(self) -> str:
        """The reference variant: ``baseline``, else ``conventional`` if listed, else the first."""
        if self.baseline is not None:
            return self.baseline
        return "conventional" if "conventional" in self.variants else self.variants[0]

    @property
    def n_runs(self) -> int:
        """Number of runs of the expansion."""
        points = math.prod(len(v) for v in self.grid.values())
        return len(self.scenarios) * points * self.seeds.count * len(self.variants)

    @property
    def base_dir(self) -> Path | None:
        """Folder relative scenario paths are resolved against (the campaign file's), if any."""
        return Path(self._base_dir) if self._base_dir is not None else None


def builtin_campaigns() -> dict[str, str]:
    """Built-in campaign names and the first line of their descriptions."""
    return builtin_specs(_FOLDER)


def _unknown_field(loc: tuple[int | str, ...]) -> str:
    allowed = CampaignSpec.model_fields if len(loc) == 1 else SeedsSpec.model_fields
    return "unknown field; allowed: " + ", ".join(allowed)


def load_campaign(source: str | Path | Mapping[str, Any]) -> CampaignSpec:
    """Load and validate a campaign: a built-in name, a YAML path or an already-parsed mapping.

    Raises :class:`CampaignError` naming the field, the value and what is allowed.
    """
    base_dir: Path | None = None
    if isinstance(source, Mapping):
        data: dict[str, Any] = dict(source)
        label = str(data.get("name", "<mapping>"))
    else:
        label = str(source)
        data, base_dir = read_spec(
            label,
            kind="campaign",
            folder=_FOLDER,
            error=CampaignError,
            mapping_hint=f"mapping of the keys {', '.join(CampaignSpec.model_fields)}",
        )
    try:
        spec = CampaignSpec.model_validate(data)
    except ValidationError as exc:
        name = str(data.get("name", label))
        raise CampaignError(
            format_validation_error(
                exc,
                f"campaign {name!r}",
                max_input_chars=80,
                strip_value_error=True,
                unknown_field=_unknown_field,
            )
        ) from None
    spec._base_dir = str(base_dir) if base_dir is not None else None
    return spec
