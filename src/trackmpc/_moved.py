"""Module paths of earlier releases: importing one still works, warns (DeprecationWarning) and
gives the module at its new home, so a user's script has one release to move.

The layout moved from modules by size to packages by concept (model, estimation, control, sim,
scenario, analysis, plots, io, integrations, cli); :data:`MOVED_MODULES` and
:data:`MOVED_PACKAGES` are the map, old -> new, relative to ``trackmpc``.
"""

from __future__ import annotations

import importlib
import importlib.abc
import importlib.machinery
import sys
import warnings
from types import ModuleType

__all__ = ["MOVED_MODULES", "MOVED_PACKAGES", "REMOVED_PACKAGES", "forward", "install", "new_name"]

MOVED_MODULES: dict[str, str] = {
    "bench": "analysis.bench",
    "budget": "analysis.budget",
    "budget_disturbances": "analysis.budget_disturbances",
    "calibration": "analysis.calibration",
    "checks": "control.check",
    "checks_cases": "control.check_cases",
    "checks_report": "control.check_report",
    "control.controller": "control.nmpc.controller",
    "control.dead_reckoning": "control.supervisor.dead_reckoning",
    "control.estimate_guard": "estimation.guard",
    "control.estimation": "control.supervisor.estimate",
    "control.fixes": "control.supervisor.fixes",
    "control.nmpc_law": "control.nmpc.law",
    "control.ocp": "control.nmpc.ocp",
    "control.ocp_config": "control.nmpc.config",
    "control.ocp_problem": "control.nmpc.problem",
    "control.offset": "control.nmpc.offset",
    "control.plan_memory": "control.supervisor.plan_memory",
    "control.pose_input": "control.supervisor.pose_input",
    "control.reference_clock": "control.supervisor.reference_clock",
    "control.safety": "control.supervisor.screen",
    "control.shaping": "control.supervisor.shaping",
    "control.slip_horizon": "control.nmpc.slip_horizon",
    "control.supervisor_config": "control.supervisor.config",
    "control.tracking_loss": "control.supervisor.tracking_loss",
    "feedforward": "model.feedforward",
    "fileio": "io.files",
    "kinematics": "model.kinematics",
    "limits": "model.limits",
    "logs.frames": "io.ros_frames",
    "logs.identify": "estimation.identify",
    "logs.mcap_io": "io.mcap",
    "logs.mcap_reader": "io.mcap_reader",
    "logs.mcap_topics": "io.mcap_topics",
    "logs.mcap_writer": "io.mcap_writer",
    "logs.messages": "io.ros_messages",
    "logs.msgdefs": "io.msgdefs",
    "logs.prior": "estimation.prior",
    "logs.replay": "analysis.replay",
    "metrics": "sim.metrics",
    "registry": "control.registry",
    "run": "scenario.run",
    "scenario_blocks": "scenario.simulator_blocks",
    "scenario_controller": "scenario.controller_block",
    "scenario_course": "scenario.course_blocks",
    "scenario_vehicle": "scenario.vehicle_blocks",
    "sim.runlog": "io.runlog",
    "slip": "estimation.lm",
    "slip_ekf": "estimation.ekf",
    "slip_map": "model.slip_map",
    "tune.preset": "scenario.preset",
    "specfile": "scenario.specfile",
    "vehicle": "model.vehicle",
}
MOVED_PACKAGES: dict[str, str] = {
    "baselines": "control.baselines",
    "campaign": "analysis.campaign",
    "experiments": "analysis.experiments",
    "reliability": "analysis.reliability",
    "ros": "integrations.ros",
    "tune": "analysis.tune",
}
#: Packages of earlier releases that are gone: their names and where each lives now.
REMOVED_PACKAGES: dict[str, dict[str, str]] = {
    "logs": {
        "Identification": "estimation.identify",
        "IdentifyConfig": "estimation.identify",
        "SlipFit": "estimation.identify",
        "identify_slip": "estimation.identify",
        "SlipPrior": "estimation.prior",
        "apply_prior": "estimation.prior",
        "load_prior": "estimation.prior",
        "prior_to_yaml": "estimation.prior",
        "fit_figure": "plots.identification",
        "McapLogWriter": "io.mcap",
        "MeasurementSource": "io.mcap",
        "load_log": "io.mcap",
        "read_mcap": "io.mcap",
        "write_mcap": "io.mcap",
        "ReplayReport": "analysis.replay",
        "log_measurements": "analysis.replay",
        "replay": "analysis.replay",
    },
}
_PREFIX = "trackmpc."


def new_name(fullname: str) -> str | None:
    """The module's name now, or None when ``fullname`` did not move."""
    if not fullname.startswith(_PREFIX):
        return None
    rest = fullname[len(_PREFIX) :]
    if rest in MOVED_MODULES:
        return _PREFIX + MOVED_MODULES[rest]
    head, _, tail = rest.partition(".")
    if head in MOVED_PACKAGES:
        return _PREFIX + MOVED_PACKAGES[head] + ("." + tail if tail else "")
    return None


class _Alias(importlib.abc.Loader):
    def __init__(self, target: str) -> None:
        self.target = target

    def create_module(self, spec: importlib.machinery.ModuleSpec) -> ModuleType:
        return importlib.import_module(self.target)

    def exec_module(self, module: ModuleType) -> None:
        # the module at its new home is already executed: nothing to run twice
        return None


class _RemovedPackage(importlib.abc.Loader):
    """A gone package: the parent of its moved modules, and its names from their new homes."""

    def create_module(self, spec: importlib.machinery.ModuleSpec) -> ModuleType:
        module = ModuleType(spec.name)
        module.__path__ = []  # a package: its submodules are found by the finder
        names = REMOVED_PACKAGES[spec.name[len(_PREFIX) :]]

        def forward(name: str) -> object:
            if name not in names:
                raise AttributeError(f"module {spec.name!r} has no attribute {name!r}")
            home = importlib.import_module(_PREFIX + names[name])
            warnings.warn(
                f"{spec.name}.{name} moved to {home.__name__}.{name}; the old path goes in the "
                "next release",
                DeprecationWarning,
                stacklevel=2,
            )
            return getattr(home, name)

        module.__getattr__ = forward  # type: ignore[method-assign]
        return module

    def exec_module(self, module: ModuleType) -> None:
        return None


class _MovedFinder(importlib.abc.MetaPathFinder):
    def find_spec(
        self, fullname: str, path: object = None, target: object = None
    ) -> importlib.machinery.ModuleSpec | None:
        if fullname.startswith(_PREFIX) and fullname[len(_PREFIX) :] in REMOVED_PACKAGES:
            warnings.warn(
                f"{fullname} is gone: its modules moved (docs/architecture.md has the map)",
                DeprecationWarning,
                stacklevel=2,
            )
            return importlib.machinery.ModuleSpec(fullname, _RemovedPackage(), is_package=True)
        new = new_name(fullname)
        if new is None:
            return None
        warnings.warn(
            f"{fullname} moved to {new}; the old path goes in the next release",
            DeprecationWarning,
            stacklevel=2,
        )
        return importlib.machinery.ModuleSpec(fullname, _Alias(new))


def install() -> None:
    """Put the finder of old module paths on ``sys.meta_path`` (once)."""
    if not any(isinstance(f, _MovedFinder) for f in sys.meta_path):
        sys.meta_path.insert(0, _MovedFinder())


def forward(package: str, name: str, old_module: str) -> object:
    """An attribute of a package that was a module of the same name in earlier releases.

    ``from trackmpc.scenario import load_scenario`` meant the module ``trackmpc/scenario.py``,
    now :mod:`trackmpc.scenario.spec`: the package's ``__getattr__`` calls this, which warns and
    returns the attribute from its new home (AttributeError for a name that module never had).
    """
    module = importlib.import_module(_PREFIX + old_module)
    exported = getattr(module, "__all__", ())
    if name not in exported:
        raise AttributeError(f"module {package!r} has no attribute {name!r}")
    warnings.warn(
        f"{package}.{name} moved to {module.__name__}.{name}; the old path goes in the next "
        "release",
        DeprecationWarning,
        stacklevel=3,
    )
    return getattr(module, name)
