"""Controller presets: a controller and its tuned parameters in a YAML file.

``trackmpc tune`` writes the best trial of a study as::

    name: improved-tuned
    description: improved tuned on set tune (...)
    controller:                       # a scenario's controller block
      variant: improved
      params: {q_weights: [50.0, 50.0, 7.3], r_weights: [1.1, 1.1], horizon_steps: 14}
    tuned:                            # where it came from (not read back as parameters)
      study: improved@tune
      storage: sqlite:///runs/tune-improved/study.db
      trial: 17
      value: 0.842
      ...

Use it as a :class:`~trackmpc.control.registry.ControllerChoice` (:func:`load_preset`)::

    trackmpc.run("field-50kg", controller=trackmpc.analysis.tune.load_preset("preset.yaml"))

which runs the controller with exactly the tuned parameters, or as scenario overrides
(:func:`preset_overrides`; the same as pasting the ``controller`` block into a scenario), which is
how the study ran it: the scenario's common controller settings (limits, supervisor and NMPC
keys) apply, and the tuned parameters on top.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from enum import Enum
from pathlib import Path
from typing import Any

import yaml
from pydantic import Field, model_validator

from trackmpc.control.registry import ControllerChoice
from trackmpc.errors import TuneError
from trackmpc.io.files import atomic_write_text
from trackmpc.scenario.controller_block import ControllerSpec, controller_choice
from trackmpc.scenario.specfile import StrictModel, load_model

__all__ = [
    "is_preset_path",
    "load_preset",
    "plain",
    "preset_name",
    "preset_overrides",
    "write_preset",
]

_HEADER = (
    "# trackmpc controller preset, written by `trackmpc tune`.\n"
    "# Python: trackmpc.run(scenario, controller=trackmpc.analysis.tune.load_preset(PATH));\n"
    "# a scenario: paste the controller block (or pass it as overrides).\n"
)


class _Preset(StrictModel):
    name: str = Field(min_length=1)
    description: str = ""
    controller: ControllerSpec  # the scenario's controller block: variant, params, settings
    tuned: dict[str, Any] = Field(default_factory=dict)

    @model_validator(mode="after")
    def _names_its_controller(self) -> _Preset:
        if "variant" not in self.controller.model_fields_set:
            raise ValueError("controller.variant is required: the controller the preset is for")
        return self


def plain(value: Any) -> Any:
    """``value`` as plain YAML/JSON data: tuples -> lists, enums -> their values, NumPy scalars
    -> Python numbers."""
    if isinstance(value, Enum):
        return plain(value.value)
    if isinstance(value, Mapping):
        return {str(k): plain(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [plain(v) for v in value]
    if hasattr(value, "item") and callable(value.item):  # NumPy scalar
        return plain(value.item())
    if isinstance(value, float) and not math.isfinite(value):
        raise TuneError(f"preset value {value!r} is not allowed: parameters must be finite")
    return value


def write_preset(
    path: str | Path,
    choice: ControllerChoice,
    *,
    name: str,
    description: str = "",
    tuned: Mapping[str, Any] | None = None,
) -> Path:
    """Write ``choice`` as a preset file (atomically); returns the path."""
    doc = {
        "name": name,
        "description": description,
        "controller": {"variant": choice.name, "params": plain(choice.params)},
        "tuned": plain(dict(tuned or {})),
    }
    _read(doc)
    text = _HEADER + yaml.safe_dump(doc, sort_keys=False, default_flow_style=None, width=100)
    atomic_write_text(path, text)
    return Path(path)


def _read(source: str | Path | Mapping[str, Any]) -> _Preset:
    preset, _ = load_model(source, _Preset, kind="preset", folder="presets", error=TuneError)
    return preset


def is_preset_path(name: object) -> bool:
    """True for a controller given as a preset file (a ``.yaml`` or ``.yml`` path), which every
    command and :func:`trackmpc.run` accept wherever a controller name is."""
    return isinstance(name, (str, Path)) and str(name).lower().endswith((".yaml", ".yml"))


def load_preset(path: str | Path) -> ControllerChoice:
    """The :class:`~trackmpc.control.registry.ControllerChoice` of a preset file (module docstring):
    its variant with its ``params`` (and any common controller settings the block gives)."""
    return controller_choice(_read(path).controller)


def preset_name(path: str | Path) -> str:
    """The ``name`` of a preset file (its label in comparisons)."""
    return _read(path).name


def preset_overrides(path: str | Path) -> dict[str, Any]:
    """Scenario overrides that run a preset's controller: ``{"controller": {variant, params}}``."""
    return {"controller": _read(path).controller.model_dump(mode="json", exclude_unset=True)}
