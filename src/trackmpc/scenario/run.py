"""One function from scenario to result: :func:`run`.

Every command (``simulate``, ``compare``, ``ablate``, ``reproduce``, ``campaign``, ``faults``,
``bench``, ``tune``) goes through :func:`run` or :func:`run_setup`, so one scenario and one
controller name give the same controller, the same plant and the same noise everywhere::

    result = trackmpc.run("paper-sim", controller="pure-pursuit", seed=3)   # = run.run(...)
    result.metrics.lateral_cm.mean, result.log["cmd_v_sl_mps"]

``controller`` may be:

* None -- the scenario's own controller (its ``controller`` block);
* a name (``"improved"``, ``"stanley"``, ``"my_pkg.mod:MyTracker"``, an entry point) -- run with
  the scenario's common controller settings (limits, supervisor and, for NMPC presets, NMPC
  settings; see :meth:`trackmpc.sim.setup.SimulationSetup.choice_for`);
* a :class:`~trackmpc.control.registry.ControllerChoice` -- a name with explicit parameters;
* a :class:`~trackmpc.control.nmpc.presets.ControllerConfig` -- an NMPC configuration, used as
  given (its own limits included);
* a callable ``factory(context) -> Controller`` (a class taking a
  :class:`~trackmpc.control.registry.ControllerContext` qualifies);
* a ready :class:`~trackmpc.interfaces.Controller` instance built for this scenario's reference.
"""

from __future__ import annotations

import os
import sys
import time
import types
from collections.abc import Callable, Mapping
from dataclasses import dataclass, replace
from typing import Any

from trackmpc.control.law import Clock
from trackmpc.control.nmpc.controller import TrackingController
from trackmpc.control.nmpc.presets import ControllerConfig
from trackmpc.control.registry import ControllerChoice, ControllerContext, build_controller, resolve
from trackmpc.errors import InvalidParameterError
from trackmpc.interfaces import Controller
from trackmpc.io.runlog import RunLog
from trackmpc.sim.metrics import RunMetrics, compute_metrics
from trackmpc.sim.setup import SimulationSetup
from trackmpc.sim.simulate import closed_loop

__all__ = [
    "Run",
    "context_for",
    "controller_config",
    "controller_in_context",
    "make_controller",
    "prepare",
    "run",
    "run_setup",
]


@dataclass(frozen=True)
class Run:
    """The result of one closed-loop run.

    Attributes
    ----------
    setup : SimulationSetup
        What was simulated.
    log : RunLog
        Every step (truth, measurement, command, reference, estimates).
    metrics : RunMetrics
        The paper's indicators and the controller statistics.
    wall_s : float
        Wall time of the run (s).
    scenario : Scenario or None
        The validated scenario the setup was built from (None for a setup given directly).
    """

    setup: SimulationSetup
    log: RunLog
    metrics: RunMetrics
    wall_s: float
    scenario: Any = None

    @property
    def controller_name(self) -> str:
        """Name of the controller that ran."""
        return str(self.log.metadata.get("variant", ""))


def prepare(
    scenario: Any,
    *,
    seed: int | None = None,
    duration_s: float | None = None,
    overrides: Mapping[str, Any] | None = None,
) -> tuple[Any, SimulationSetup]:
    """Load (a name or path), apply overrides and build a scenario: ``(Scenario, setup)``."""
    from trackmpc.scenario.spec import Scenario, build, load_scenario

    if isinstance(scenario, (str, os.PathLike)):
        sc = load_scenario(scenario)
    elif isinstance(scenario, Scenario):
        sc = scenario
    else:
        raise InvalidParameterError(
            f"scenario = {scenario!r} is not allowed: give a built-in name, a YAML path or a "
            "trackmpc.scenario.spec.Scenario"
        )
    changes: dict[str, Any] = dict(overrides or {})
    if seed is not None:
        changes["seed"] = int(seed)
    if duration_s is not None:
        changes["duration_s"] = float(duration_s)
    if changes:
        sc = sc.with_overrides(changes)
    return sc, build(sc)


def context_for(setup: SimulationSetup, clock: Clock | None = None) -> ControllerContext:
    """The context controllers are built in for ``setup``."""
    return ControllerContext(
        vehicle=setup.controller_vehicle,
        reference=setup.reference,
        limits=setup.limits,
        period_s=setup.period_s,
        clock=clock,
    )


def controller_config(setup: SimulationSetup, name: str | ControllerChoice | None = None) -> Any:
    """The configuration dataclass controller ``name`` (default: the scenario's; a
    :class:`ControllerChoice` adds its parameters to the scenario's settings) runs with on
    ``setup`` -- for example to modify it and pass it back as ``controller=``."""
    if isinstance(name, ControllerChoice):
        base = setup.choice_for(name.name)
        choice = ControllerChoice(name=name.name, params={**base.params, **name.params})
    else:
        choice = setup.controller if name is None else setup.choice_for(name)
    entry = resolve(choice.name)
    if entry.config is None:
        raise InvalidParameterError(f"controller {choice.name!r} has no configuration object")
    return entry.config(context_for(setup), choice.params)


def make_controller(
    setup: SimulationSetup, controller: Any = None, clock: Clock | None = None
) -> Controller:
    """Build ``controller`` (module docstring for what it may be) for ``setup``."""
    return controller_in_context(
        context_for(setup, clock), controller, setup.controller, setup.choice_for
    )


def controller_in_context(
    context: ControllerContext,
    controller: Any,
    default: ControllerChoice | str,
    choice_for: Callable[[str], ControllerChoice] | None = None,
) -> Controller:
    """Build ``controller`` (module docstring for what it may be) in ``context``.

    ``default`` is what None means; ``choice_for(name)`` turns a name into a choice with a
    scenario's common settings (without one, a name gets the preset's own settings).  The one
    dispatch for :func:`make_controller` and for replaying a vehicle's log (no scenario).
    """
    from trackmpc.scenario.preset import is_preset_path

    clock = context.clock
    if controller is None:
        return build_controller(default, context)
    if is_preset_path(controller):
        from trackmpc.scenario.preset import load_preset

        return build_controller(load_preset(controller), context)
    if isinstance(controller, str):
        choice = choice_for(controller) if choice_for is not None else controller
        return build_controller(choice, context)
    if isinstance(controller, ControllerChoice):
        return build_controller(controller, context)
    if isinstance(controller, ControllerConfig):
        return TrackingController(context.vehicle, controller, context.reference, clock=clock)
    if hasattr(controller, "step") and not isinstance(controller, type):
        return controller
    if callable(controller):
        built = controller(context)
        if not hasattr(built, "step"):
            raise InvalidParameterError(
                f"controller factory {controller!r} returned {built!r}, "
                "which has no step(measurement) method"
            )
        return built
    raise InvalidParameterError(
        f"controller = {controller!r} is not allowed: give a name, a ControllerChoice, a "
        "ControllerConfig, a factory(context) or a controller instance"
    )


def run_setup(
    setup: SimulationSetup,
    controller: Any = None,
    *,
    progress: Callable[[float], None] | None = None,
    clock: Clock | None = None,
    duration_s: float | None = None,
    scenario: Any = None,
) -> Run:
    """Run a built setup with ``controller`` and compute its metrics."""
    if duration_s is not None:
        setup = replace(setup, duration_s=float(duration_s))
    ctrl = make_controller(setup, controller, clock)
    start = time.perf_counter()
    log: RunLog = closed_loop(setup, ctrl, progress)
    wall = time.perf_counter() - start
    return Run(
        setup=setup,
        log=log,
        metrics=compute_metrics(log, setup.reference),
        wall_s=wall,
        scenario=scenario,
    )


def run(
    scenario: Any,
    controller: Any = None,
    *,
    seed: int | None = None,
    duration_s: float | None = None,
    overrides: Mapping[str, Any] | None = None,
    progress: Callable[[float], None] | None = None,
    clock: Clock | None = None,
) -> Run:
    """Run one scenario in closed loop (module docstring).

    Parameters
    ----------
    scenario : Scenario, str or os.PathLike
        A loaded scenario, a built-in name or a YAML path.
    controller : optional
        Which controller (module docstring); None = the scenario's.
    seed : int, optional
        Noise seed instead of the scenario's.
    duration_s : float, optional
        Simulated time instead of the scenario's (s).
    overrides : mapping, optional
        Changes to the scenario, merged like ``extends`` (e.g. ``{"payload": {"mass_kg": 50}}``).
    progress : callable, optional
        Called with the completed fraction (0..1) every simulated second.
    clock : callable, optional
        The controller's clock (a fake one makes deadline accounting machine-independent).

    Returns
    -------
    Run
    """
    sc, setup = prepare(scenario, seed=seed, duration_s=duration_s, overrides=overrides)
    return run_setup(setup, controller, progress=progress, clock=clock, scenario=sc)


class _CallableModule(types.ModuleType):
    """``trackmpc.run(...)`` is :func:`run`: the module is callable, so the one entry point reads
    as the issue and every example spell it, while ``trackmpc.scenario.run.run_setup`` and the other
    names of this module stay where they are."""

    def __call__(self, *args: Any, **kwargs: Any) -> Run:
        return run(*args, **kwargs)


sys.modules[__name__].__class__ = _CallableModule
