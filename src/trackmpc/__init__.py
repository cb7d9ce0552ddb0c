"""trackmpc: terrain-aware, slip-adaptive NMPC trajectory tracking for tracked agricultural
vehicles.

After Zeng et al., "Trajectory Tracking Control of an Agricultural Tracked Vehicle Based on
Nonlinear Model Predictive Control", Agriculture 2026, 16(7), 816.
"""

from trackmpc import _moved
from trackmpc._version import __version__
from trackmpc.control.check import check_controller
from trackmpc.control.nmpc.controller import TrackingController
from trackmpc.control.nmpc.presets import ControllerConfig
from trackmpc.control.registry import register
from trackmpc.interfaces import Command, Measurement, Status
from trackmpc.model.vehicle import Payload, VehicleParams
from trackmpc.reference import Reference

_moved.install()


def __getattr__(name: str) -> object:
    # ``trackmpc.run(...)``: the callable module trackmpc.scenario.run, imported on first use (it
    # pulls in
    # the simulator, which a vehicle integration does not need)
    if name == "run":
        import importlib

        return importlib.import_module("trackmpc.scenario.run")
    raise AttributeError(f"module 'trackmpc' has no attribute {name!r}")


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
