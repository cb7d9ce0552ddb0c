"""What the node controls with: vehicle, limits, controller choice, reference and slip prior.

:func:`node_control` turns the node's parameters into a :class:`NodeControl`, the same objects
every other command uses (:mod:`trackmpc.scenario.run`, :mod:`trackmpc.control.registry`):

* with ``scenario``: its controller vehicle, limits, controller choice (the ``controller``
  parameter picks another one with the scenario's common settings, as ``simulate --variant``
  does) and reference;
* without: the nominal vehicle (Table 1), the Table 2 limits and controller ``improved``;
* ``controller_params`` (a YAML mapping) is merged into the choice's parameters;
* ``reference_file`` (waypoints) replaces the reference; with ``reference_topic`` the reference
  arrives as a nav_msgs/Path and the controller is (re)built for each one;
* ``slip_prior`` (from ``trackmpc identify``) starts the controller's slip estimator from its k
  (:func:`trackmpc.estimation.prior.apply_prior`).

Everything is checked at configure: a wrong controller name or parameter fails the
configuration with the registry's message, before any reference arrives.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, replace
from typing import Any

import numpy as np
import yaml

from trackmpc.control.registry import ControllerChoice, ControllerContext, build_controller, resolve
from trackmpc.errors import InvalidParameterError
from trackmpc.estimation.prior import SlipPrior, apply_prior, load_prior
from trackmpc.integrations.ros.convert import read_waypoints
from trackmpc.integrations.ros.params import NodeParams
from trackmpc.interfaces import Controller
from trackmpc.model.limits import InputLimits
from trackmpc.model.vehicle import VehicleParams
from trackmpc.reference import Reference
from trackmpc.sim.setup import SimulationSetup

__all__ = ["NodeControl", "node_control"]

_LOG = logging.getLogger(__name__)

#: Controller of a node configured without a scenario.
DEFAULT_CONTROLLER = "improved"


@dataclass(frozen=True)
class NodeControl:
    """The parts a controller is built from (module docstring).

    Attributes
    ----------
    context : ControllerContext
        Vehicle, limits, period; its reference is None until one is known.
    choice : ControllerChoice
    setup : SimulationSetup or None
        The scenario's set-up (log metadata and replay), when configured from a scenario.
    prior : SlipPrior or None
    prior_segment : str or None
    """

    context: ControllerContext
    choice: ControllerChoice
    setup: SimulationSetup | None = None
    prior: SlipPrior | None = None
    prior_segment: str | None = None

    @property
    def reference(self) -> Reference | None:
        """The reference known at configure (None: it comes from a topic)."""
        return self.context.reference

    @property
    def limits(self) -> InputLimits:
        return self.context.limits

    @property
    def period_s(self) -> float:
        return self.context.period_s

    def build(
        self, reference: Reference | None = None, last_command: np.ndarray | None = None
    ) -> Controller:
        """A controller for ``reference`` (default: the configured one); ``last_command`` is the
        command applied now, from which its first commands are rate-limited."""
        context = self.context if reference is None else replace(self.context, reference=reference)
        if context.reference is None:
            raise InvalidParameterError(
                "controller is not allowed without a reference: give "
                "scenario, reference_file or reference_topic"
            )
        controller = build_controller(self.choice, context)
        if last_command is not None and np.any(np.asarray(last_command) != 0.0):
            controller.reset(last_command=np.asarray(last_command, dtype=float))
        if self.prior is not None and not apply_prior(controller, self.prior, self.prior_segment):
            _LOG.warning(
                "controller %s has no slip estimator: the slip prior is not used", controller.name
            )
        return controller


def _controller_params(text: str | None) -> dict[str, Any]:
    if text is None:
        return {}
    try:
        value = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        raise InvalidParameterError(
            f"NodeParams.controller_params = {text!r} is not allowed: it is not YAML ({exc})"
        ) from None
    if value is None:
        return {}
    if not isinstance(value, dict):
        raise InvalidParameterError(
            f"NodeParams.controller_params = {text!r} is not allowed: "
            "it must be a YAML mapping such as '{deadline_s: 0.08}'"
        )
    return {str(k): v for k, v in value.items()}


def node_control(params: NodeParams, clock: Any = None) -> NodeControl:
    """The node's :class:`NodeControl` (module docstring); ``clock`` is the controller's
    deadline clock (default ``time.perf_counter``)."""
    from trackmpc.scenario.run import context_for, prepare

    extra = _controller_params(params.controller_params)
    setup = None
    if params.scenario is not None:
        _, setup = prepare(params.scenario)
        context = context_for(setup, clock)
        choice = (
            setup.controller if params.controller is None else setup.choice_for(params.controller)
        )
    else:
        vehicle = VehicleParams()
        context = ControllerContext(
            vehicle=vehicle,
            reference=None,  # type: ignore[arg-type]
            limits=InputLimits(),
            period_s=vehicle.control_period_s,
            clock=clock,
        )
        choice = ControllerChoice(name=params.controller or DEFAULT_CONTROLLER)
    choice = ControllerChoice(name=choice.name, params={**choice.params, **extra})
    entry = resolve(choice.name)
    if entry.config is not None:
        entry.config(context, choice.params)  # rejects unknown or invalid parameters now
    if params.reference_topic is not None:
        context = replace(context, reference=None)  # type: ignore[arg-type]  # as above
    elif params.reference_file is not None:
        waypoints = read_waypoints(params.reference_file)
        context = replace(
            context,
            reference=Reference.from_waypoints(
                waypoints, params.reference_speed_mps, vehicle=context.vehicle
            ),
        )
    prior = load_prior(params.slip_prior) if params.slip_prior is not None else None
    if (
        prior is not None
        and params.slip_prior_segment is not None
        and params.slip_prior_segment not in prior.segments
    ):
        raise InvalidParameterError(
            f"NodeParams.slip_prior_segment = {params.slip_prior_segment!r} is not allowed: "
            f"the prior has {', '.join(sorted(prior.segments)) or 'no segments'}"
        )
    return NodeControl(
        context=context,
        choice=choice,
        setup=setup,
        prior=prior,
        prior_segment=params.slip_prior_segment,
    )
