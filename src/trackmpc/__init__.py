"""trackmpc: terrain-aware, slip-adaptive NMPC trajectory tracking for tracked agricultural
vehicles.

After Zeng et al., "Trajectory Tracking Control of an Agricultural Tracked Vehicle Based on
Nonlinear Model Predictive Control", Agriculture 2026, 16(7), 816.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING

from trackmpc import _moved
from trackmpc._version import __version__

if TYPE_CHECKING:
    from trackmpc.control.check import check_controller
    from trackmpc.control.nmpc.controller import TrackingController
    from trackmpc.control.nmpc.presets import ControllerConfig
    from trackmpc.control.registry import register
    from trackmpc.interfaces import Command, Measurement, Status
    from trackmpc.model.vehicle import Payload, VehicleParams
    from trackmpc.reference import Reference

_moved.install()

#: The public names and the module each is imported from on first use: ``import trackmpc`` (or
#: a light submodule such as ``trackmpc.formatting``) does not load CasADi or the controllers.
_PUBLIC = {
    "Command": "trackmpc.interfaces",
    "ControllerConfig": "trackmpc.control.nmpc.presets",
    "Measurement": "trackmpc.interfaces",
    "Payload": "trackmpc.model.vehicle",
    "Reference": "trackmpc.reference",
    "Status": "trackmpc.interfaces",
    "TrackingController": "trackmpc.control.nmpc.controller",
    "VehicleParams": "trackmpc.model.vehicle",
    "check_controller": "trackmpc.control.check",
    "register": "trackmpc.control.registry",
}


def __getattr__(name: str) -> object:
    # ``trackmpc.run(...)``: the callable module trackmpc.scenario.run (it pulls in the
    # simulator, which a vehicle integration does not need)
    if name == "run":
        return importlib.import_module("trackmpc.scenario.run")
    if name in _PUBLIC:
        value = getattr(importlib.import_module(_PUBLIC[name]), name)
        globals()[name] = value  # the next access is a plain attribute
        return value
    raise AttributeError(f"module 'trackmpc' has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_PUBLIC) | {"run"})


__all__ = [
    "Command",
    "ControllerConfig",
    "Measurement",
    "Payload",
    "Reference",
    "Status",
    "TrackingController",
    "VehicleParams",
    "__version__",
    "check_controller",
    "register",
]
