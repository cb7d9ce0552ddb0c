"""Controller registry: a name -> a controller built for one vehicle and one reference.

Every command and the ROS node build their controller here, so a name means the same controller
everywhere. Names, in the order they are looked up:

* the NMPC presets of :data:`trackmpc.control.nmpc.presets.PRESETS`;
* the baselines of :mod:`trackmpc.control.baselines`;
* the names registered in this process with :func:`register` (``trackmpc.register``);
* entry points in the group ``trackmpc.controllers`` of any installed distribution;
* a ``module:Class`` (or ``module:function``) string, imported on demand.

An unknown name is an error that suggests the closest known names. A preset file written by
``trackmpc tune`` is accepted wherever a name is (:mod:`trackmpc.scenario.preset`).

A user's controller is a class (or factory function) taking ``(context, **params)``, or with a
``from_context(context, **params)`` classmethod, where ``context`` is a
:class:`ControllerContext`, and returning an object with ``name``, ``reset()`` and
``step(Measurement) -> Command`` (:class:`trackmpc.interfaces.Controller`).

Parameters: a :class:`ControllerChoice` pairs a name with keyword parameters. For an NMPC preset
they override fields of its :class:`~trackmpc.control.nmpc.presets.ControllerConfig`, some of its
:class:`~trackmpc.control.nmpc.ocp.OcpConfig` and, as ``estimator_<field>``, of its estimator
configuration; for a baseline, fields of its config dataclass; a user's class gets them as keyword
arguments. The limits and the control period always come from the context.

The names of each kind and the parameters in full: docs/controller-notes.md.
"""

from __future__ import annotations

import importlib
import inspect
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field, fields, replace
from importlib import metadata
from typing import Any

from trackmpc._validate import config_with
from trackmpc.control.baselines import BASELINES, BaselineController
from trackmpc.control.law import Clock
from trackmpc.errors import InvalidParameterError, UnknownControllerError
from trackmpc.interfaces import Controller
from trackmpc.model.limits import InputLimits
from trackmpc.model.vehicle import VehicleParams
from trackmpc.reference import Reference

__all__ = [
    "ControllerChoice",
    "ControllerContext",
    "ControllerEntry",
    "ENTRY_POINT_GROUP",
    "build_controller",
    "common_params",
    "controller_names",
    "did_you_mean",
    "nmpc_config",
    "register",
    "resolve",
    "unknown_controllers",
    "unregister",
]

#: Entry-point group in which installed distributions register controllers.
ENTRY_POINT_GROUP = "trackmpc.controllers"

#: OcpConfig fields an NMPC choice may override directly.
_OCP_KEYS = (
    "horizon_steps",
    "control_steps",
    "q_weights",
    "q_weights_rtk_fixed",
    "error_frame",
    "lag_weight_far",
    "lag_weight_saturated",
    "lag_far_m",
    "r_weights",
    "s_weights",
    "solver",
)
#: Prefix of the shortcuts into the preset's estimator configuration (LMConfig or EkfConfig):
#: ``estimator_prior_weight`` sets ``estimator.prior_weight``.
_ESTIMATOR_PREFIX = "estimator_"


@dataclass(frozen=True, kw_only=True)
class ControllerContext:
    """What a controller factory is given: the vehicle as the controller knows it, the
    reference, the limits in force, the control period and the clock.

    Attributes
    ----------
    vehicle : VehicleParams
        The controller's knowledge of the vehicle (nominal Table 1 unless measured).
    reference : Reference
        The trajectory to track.
    limits : InputLimits
        Amplitude and increment limits every command must respect.
    period_s : float
        Control period (s).
    clock : callable or None
        Monotonic clock in seconds for deadlines and step times (None: ``time.perf_counter``).
    """

    vehicle: VehicleParams
    reference: Reference
    limits: InputLimits = field(default_factory=InputLimits)
    period_s: float = 0.1
    clock: Clock | None = None


@dataclass(frozen=True, kw_only=True)
class ControllerChoice:
    """A controller by name with its parameters (see the module docstring).

    Attributes
    ----------
    name : str
        A registered name, an entry point's name or ``module:Class``.
    params : mapping
        Keyword parameters of the controller's configuration.
    """

    name: str
    params: Mapping[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if not isinstance(self.name, str) or not self.name:
            raise InvalidParameterError(
                f"ControllerChoice.name = {self.name!r} is not allowed: "
                "it must be a controller name or module:Class"
            )
        object.__setattr__(self, "params", dict(self.params))


@dataclass(frozen=True)
class ControllerEntry:
    """One registered controller.

    Attributes
    ----------
    name : str
    kind : str
        ``"nmpc"``, ``"baseline"`` or ``"plugin"``.
    description : str
        One line for ``trackmpc controllers`` and the README.
    factory : callable
        ``factory(context, params) -> Controller``.
    config : callable or None
        ``config(context, params)`` -> the configuration dataclass the controller would run with
        (None for plug-ins that have none); for tuning, docs and run metadata.
    """

    name: str
    kind: str
    description: str
    factory: Callable[[ControllerContext, Mapping[str, Any]], Controller]
    config: Callable[[ControllerContext, Mapping[str, Any]], Any] | None = None


# -- NMPC presets ---------------------------------------------------------------------------------
def nmpc_config(
    preset: str,
    params: Mapping[str, Any],
    limits: InputLimits | None = None,
    period_s: float | None = None,
) -> Any:
    """The :class:`ControllerConfig` of an NMPC preset with ``params`` applied (module
    docstring) and the context's limits and period in its OCP."""
    from trackmpc.control.nmpc.presets import PRESETS, ControllerConfig

    base = PRESETS[preset]
    params = dict(params)
    ocp_fields = {k: params.pop(k) for k in _OCP_KEYS if k in params}
    own = {f.name for f in fields(ControllerConfig)}
    est_names = {f.name for f in fields(base.estimator)}
    est_keys = sorted(_ESTIMATOR_PREFIX + n for n in est_names)
    est_fields: dict[str, Any] = {}
    for key in [k for k in params if k.startswith(_ESTIMATOR_PREFIX) and k not in own]:
        name = key[len(_ESTIMATOR_PREFIX) :]
        if name not in est_names:
            raise InvalidParameterError(
                f"controller {preset!r} does not take parameter {key!r}: its estimator "
                f"({type(base.estimator).__name__}) takes {', '.join(est_keys)}"
            )
        est_fields[name] = params.pop(key)
    if limits is not None:
        ocp_fields["limits"] = limits
    if period_s is not None:
        ocp_fields["period_s"] = float(period_s)
    ocp = replace(base.ocp, **ocp_fields) if ocp_fields else base.ocp
    estimator = replace(base.estimator, **est_fields) if est_fields else base.estimator
    allowed = sorted(own - {"ocp", "estimator"} | set(_OCP_KEYS) | set(est_keys))
    return config_with(base, {**params, "ocp": ocp, "estimator": estimator}, preset, allowed)


def unknown_controllers(names: Any) -> list[str]:
    """The names among ``names`` that are neither registered nor an importable module:Class."""
    unknown = []
    for name in names:
        try:
            resolve(name)
        except UnknownControllerError:
            unknown.append(name)
    return unknown


def _nmpc_entry(name: str) -> ControllerEntry:
    from trackmpc.control.nmpc.controller import TrackingController

    def config(context: ControllerContext, params: Mapping[str, Any]) -> Any:
        return nmpc_config(name, params, context.limits, context.period_s)

    def factory(context: ControllerContext, params: Mapping[str, Any]) -> Controller:
        return TrackingController(
            context.vehicle, config(context, params), context.reference, clock=context.clock
        )

    from trackmpc.control.nmpc.presets import PRESET_DESCRIPTIONS

    return ControllerEntry(
        name=name,
        kind="nmpc",
        description=PRESET_DESCRIPTIONS.get(name, ""),
        factory=factory,
        config=config,
    )


# -- plug-ins -------------------------------------------------------------------------------------
def _plugin_entry(name: str, target: Any) -> ControllerEntry:
    """An entry for a user class or factory function (module docstring)."""
    if not callable(target):
        raise UnknownControllerError(
            f"controller {name!r} is not allowed: {target!r} is not a class or function"
        )
    build = getattr(target, "from_context", target)

    def factory(context: ControllerContext, params: Mapping[str, Any]) -> Controller:
        try:
            controller = build(context, **dict(params))
        except TypeError as exc:
            raise InvalidParameterError(
                f"controller {name!r} could not be built from parameters {sorted(params)}: {exc}"
            ) from None
        missing = [a for a in ("name", "reset", "step") if not hasattr(controller, a)]
        if missing:
            raise UnknownControllerError(
                f"controller {name!r} is not allowed: the object it built lacks {missing} "
                "(a controller needs name, reset() and step(measurement) -> Command)"
            )
        return controller

    doc = inspect.getdoc(target) or ""
    return ControllerEntry(
        name=name, kind="plugin", description=doc.splitlines()[0] if doc else "", factory=factory
    )


def _import_target(spec: str) -> Any:
    module_name, _, attr = spec.partition(":")
    try:
        module = importlib.import_module(module_name)
    except ImportError as exc:
        raise UnknownControllerError(
            f"controller {spec!r} is not allowed: module {module_name!r} cannot be imported ({exc})"
        ) from None
    target: Any = module
    for part in attr.split("."):
        if not hasattr(target, part):
            raise UnknownControllerError(
                f"controller {spec!r} is not allowed: {module_name!r} has no attribute {attr!r}"
            )
        target = getattr(target, part)
    return target


def _entry_points() -> dict[str, metadata.EntryPoint]:
    return {ep.name: ep for ep in metadata.entry_points(group=ENTRY_POINT_GROUP)}


def _baseline_entry(name: str, cls: type[BaselineController]) -> ControllerEntry:
    def config(context: ControllerContext, params: Mapping[str, Any]) -> Any:
        return cls.configure({"name": name, **params})

    def factory(context: ControllerContext, params: Mapping[str, Any]) -> Controller:
        return cls.from_context(context, **{"name": name, **params})

    doc = (cls.__doc__ or "").strip().split("\n\n")[0]
    return ControllerEntry(
        name=name,
        kind="baseline",
        description=" ".join(doc.split()).rstrip("."),
        factory=factory,
        config=config,
    )


class _Registered:
    """The controllers registered in this process with :func:`register` (like Gymnasium's
    registry: a plug-in registers on import, every command then knows the name)."""

    def __init__(self) -> None:
        self.entries: dict[str, ControllerEntry] = {}


_REGISTERED = _Registered()


def register(
    name: str,
    factory: Callable[..., Controller],
    *,
    description: str | None = None,
    config: Callable[[ControllerContext, Mapping[str, Any]], Any] | None = None,
    replace_existing: bool = False,
) -> ControllerEntry:
    """Register a controller under ``name`` for every command of this process.

    Parameters
    ----------
    name : str
        The name (not one of the built-in NMPC presets or baselines, nor ``module:Class``).
    factory : callable
        A class or function taking ``(context, **params)`` (or a class with a
        ``from_context(context, **params)`` classmethod) and returning a controller.
    description : str, optional
        One line for ``trackmpc controllers`` (default: the first line of the docstring).
    config : callable, optional
        ``config(context, params)`` -> the configuration the controller would run with.
    replace_existing : bool
        Replace a name registered before (else that is an error).

    Returns
    -------
    ControllerEntry
    """
    from trackmpc.control.nmpc.presets import PRESETS

    if not isinstance(name, str) or not name or ":" in name or name != name.strip():
        raise InvalidParameterError(
            f"register(name={name!r}) is not allowed: give a non-empty name without ':' or "
            "surrounding spaces"
        )
    if name in PRESETS or name in BASELINES:
        raise InvalidParameterError(
            f"register(name={name!r}) is not allowed: it is a built-in controller"
        )
    if name in _REGISTERED.entries and not replace_existing:
        raise InvalidParameterError(
            f"register(name={name!r}) is not allowed: the name is registered already "
            "(pass replace_existing=True to replace it)"
        )
    entry = _plugin_entry(name, factory)
    if description is not None:
        entry = replace(entry, description=description)
    if config is not None:
        entry = replace(entry, config=config)
    _REGISTERED.entries[name] = entry
    return entry


def unregister(name: str) -> None:
    """Forget a name registered with :func:`register` (KeyError for one that is not)."""
    del _REGISTERED.entries[name]


def controller_names() -> dict[str, str]:
    """Every name that :func:`resolve` knows without a ``module:Class`` string -> its kind."""
    from trackmpc.control.nmpc.presets import PRESETS

    out = {name: "nmpc" for name in PRESETS}
    out.update({name: "baseline" for name in BASELINES})
    out.update({name: "plugin" for name in _REGISTERED.entries})
    out.update({name: "plugin" for name in _entry_points() if name not in out})
    return out


def did_you_mean(name: str) -> str:
    """``"did you mean 'stanley'? "`` for the known names closest to ``name`` ("" if none is)."""
    import difflib

    close = difflib.get_close_matches(name, list(controller_names()), n=3, cutoff=0.6)
    return f"did you mean {' or '.join(repr(c) for c in close)}? " if close else ""


def resolve(name: str) -> ControllerEntry:
    """The registry entry of ``name`` (module docstring for the look-up order)."""
    from trackmpc.control.nmpc.presets import PRESETS

    if not isinstance(name, str) or not name:
        raise UnknownControllerError(
            f"controller {name!r} is not allowed: give a name or module:Class"
        )
    if name in PRESETS:
        return _nmpc_entry(name)
    if name in BASELINES:
        return _baseline_entry(name, BASELINES[name])
    if name in _REGISTERED.entries:
        return _REGISTERED.entries[name]
    points = _entry_points()
    if name in points:
        try:
            target = points[name].load()
        except Exception as exc:  # a broken plug-in is a user error, named
            raise UnknownControllerError(
                f"controller {name!r}: its entry point "
                f"{points[name].value!r} failed to load ({exc})"
            ) from None
        return _plugin_entry(name, target)
    if ":" in name:
        return _plugin_entry(name, _import_target(name))
    raise UnknownControllerError(
        f"controller {name!r} is not known: {did_you_mean(name)}choose one of "
        f"{', '.join(controller_names())}, give module:Class or a preset file (trackmpc tune)"
    )


def common_params(name: str, common: Mapping[str, Any]) -> dict[str, Any]:
    """The part of a scenario's shared controller settings that controller ``name`` takes:
    everything for an NMPC preset, the supervisor's fields for a baseline, nothing for a
    plug-in (whose parameters only its own ``params`` block sets)."""
    from trackmpc.control.nmpc.presets import PRESETS
    from trackmpc.control.supervisor.config import SupervisorConfig

    if name in PRESETS:
        return dict(common)
    if name in BASELINES:
        keys = {f.name for f in fields(SupervisorConfig)} - {"name"}
        return {k: v for k, v in common.items() if k in keys}
    return {}


def build_controller(choice: ControllerChoice | str, context: ControllerContext) -> Controller:
    """Build the controller ``choice`` names for ``context``."""
    if isinstance(choice, str):
        choice = ControllerChoice(name=choice)
    entry = resolve(choice.name)
    return entry.factory(context, choice.params)
