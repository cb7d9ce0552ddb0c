"""Every public parameter dataclass rejects every value its declared constraints forbid.

The dataclasses deriving from :class:`trackmpc._validate.Validated` are discovered by walking
the package, so a new one is covered without editing this test.  For each field with a declared
constraint, each of the constraint's own invalid examples must raise an InvalidParameterError
(a ValueError) whose message names ``Class.field``; the constraint's valid example must be
accepted, or -- for the fields listed in ``_CROSS_FIELD_REJECTIONS`` -- rejected by the rule
named there.  Required fields are filled with their constraint's valid example.
"""

from __future__ import annotations

import dataclasses
import importlib
import inspect
import pkgutil
import re

import pytest

import trackmpc
from trackmpc._validate import Validated, constraint_of
from trackmpc.errors import InvalidParameterError

#: Modules that need an optional extra (ROS 2) and are imported only when it is installed.
_OPTIONAL = ("trackmpc.integrations.ros.",)


def _validated_classes() -> list[type]:
    found: dict[str, type] = {}
    for info in pkgutil.walk_packages(trackmpc.__path__, "trackmpc."):
        if info.name.endswith("__main__"):
            continue  # running it would start the CLI
        try:
            module = importlib.import_module(info.name)
        except ImportError:
            if info.name.startswith(_OPTIONAL):
                continue
            raise
        for _, obj in inspect.getmembers(module, inspect.isclass):
            if (
                issubclass(obj, Validated)
                and obj is not Validated
                and dataclasses.is_dataclass(obj)
            ):
                found[f"{obj.__module__}.{obj.__qualname__}"] = obj
    return [found[k] for k in sorted(found)]


CLASSES = _validated_classes()


#: Valid values for required fields a constraint cannot describe (arrays) or whose valid examples
#: would break a cross-field rule (x_min < x_max).
_REQUIRED_EXAMPLES = {
    "GridTerrain": {"heights": [[0.0, 0.1, 0.0], [0.1, 0.0, 0.1], [0.0, 0.1, 0.0]]},
    "SoilPatch": {"x_min_m": 0.0, "x_max_m": 1.0, "y_min_m": 0.0, "y_max_m": 1.0, "scale": 1.0},
    "WorldRectangle": {"x_min_m": 0.0, "x_max_m": 1.0, "y_min_m": 0.0, "y_max_m": 1.0},
    "CanopyZone": {"x_min_m": 0.0, "x_max_m": 1.0, "y_min_m": 0.0, "y_max_m": 1.0},
    "RutTerrain": {"lines": (((0.0, 0.0), (5.0, 0.0)),)},
}


#: Fields whose constraint's valid example breaks a rule across fields (or a rule of the class
#: the constraint cannot state), with what the rejection must say.  Every other valid example
#: must be accepted.
_CROSS_FIELD_REJECTIONS = {
    ("OcpConfig", "horizon_steps"): "must be <= horizon_steps",
    ("OcpConfig", "lag_weight_far"): "must be None unless error_frame is 'path'",
    ("OcpConfig", "lag_weight_saturated"): "must be None unless lag_weight_far is set",
    ("IdentifyConfig", "bootstrap_samples"): "when bootstrap_samples = 0",
    ("WorldRectangle", "x_min_m"): "must be > x_min_m",
    ("WorldRectangle", "y_min_m"): "must be > y_min_m",
    ("CanopyZone", "x_min_m"): "must be > x_min_m",
    ("CanopyZone", "y_min_m"): "must be > y_min_m",
    ("SoilPatch", "x_min_m"): "must be > x_min_m",
    ("SoilPatch", "y_min_m"): "must be > y_min_m",
    ("SensorConfig", "epoch_offset_s"): "must be < the sample period",
    ("Iso8608Terrain", "resolution_m"): "Nyquist frequency",
    ("RutTerrain", "lines"): "consecutive points differ",
    ("VehicleParams", "track_width_m"): "must be < track_gauge_m",
}


def _required(cls: type) -> dict:
    out = dict(_REQUIRED_EXAMPLES.get(cls.__name__, {}))
    for f in dataclasses.fields(cls):
        if not f.init or f.name in out:
            continue
        if f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING:
            constraint = constraint_of(f)
            assert constraint is not None, (
                f"{cls.__name__}.{f.name} is required but declares "
                "no constraint to draw a valid value from"
            )
            out[f.name] = constraint.valid_example()
    return out


def test_the_walk_finds_the_parameter_classes():
    names = {c.__name__ for c in CLASSES}
    assert {
        "VehicleParams",
        "InputLimits",
        "OcpConfig",
        "ControllerConfig",
        "SlipMap",
        "LMConfig",
        "ScreenConfig",
        "SensorConfig",
        "ActuatorConfig",
        "DynamicPlantConfig",
        "SupervisorConfig",
    } <= names


@pytest.mark.parametrize("cls", CLASSES, ids=lambda c: c.__name__)
def test_every_declared_constraint_is_enforced_with_the_projects_message(cls):
    base = _required(cls)
    cls(**base)  # the defaults (and valid required values) are accepted
    checked = 0
    for f in dataclasses.fields(cls):
        constraint = constraint_of(f)
        if constraint is None:
            continue
        rule = _CROSS_FIELD_REJECTIONS.get((cls.__name__, f.name))
        if rule is None:
            cls(**{**base, f.name: constraint.valid_example()})  # accepted
        else:
            with pytest.raises(InvalidParameterError, match=re.escape(rule)):
                cls(**{**base, f.name: constraint.valid_example()})
        for bad in constraint.invalid_examples():
            with pytest.raises(InvalidParameterError) as info:
                cls(**{**base, f.name: bad})
            assert f"{cls.__name__}.{f.name} = " in str(info.value), str(info.value)
            assert "is not allowed" in str(info.value)
            checked += 1
    has_fields = any(f.init for f in dataclasses.fields(cls))
    assert checked > 0 or not has_fields, f"{cls.__name__} declares no constraint"


def test_every_listed_cross_field_rejection_names_a_declared_field():
    declared = {
        (cls.__name__, f.name)
        for cls in CLASSES
        for f in dataclasses.fields(cls)
        if constraint_of(f) is not None
    }
    assert set(_CROSS_FIELD_REJECTIONS) <= declared
