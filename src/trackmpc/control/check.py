"""``check_controller``: the safety contract of a controller, checked like Gymnasium's check_env.

Any object with the :class:`~trackmpc.interfaces.Controller` protocol (an NMPC preset, a
baseline, a user's own class) is driven through a fixed set of cases, each started with
``reset()`` (so each command is compared with rest, or with the ``last_command`` given to
``reset``):

* ``nominal``: closed loop on an ideal ICR plant (:mod:`trackmpc.model.kinematics`, RK4) along
  the reference until past its end, clean measurements at the control rate;
* ``<field>=<value>``: the nominal measurements with one float field of
  :class:`~trackmpc.interfaces.Measurement` NaN, +inf or -inf for a few steps, then clean again;
* absurd values: positions at 1e12 m and 1e308 m, a heading of 1e6 rad, a 3 rad attitude,
  encoder speeds of 1e9 m/s, a receiver with no fix;
* timestamps repeated, running backwards, jumping 1e6 s ahead, restarting at 0;
* objects that are not a Measurement (None, a string, a dict, ``object()``, a number);
* ``fuzz``: seeded random corruption of every field of a long nominal sequence;
* ``reset(last_command)``: the first command must be within one increment of it.

The contract, at every step of every case: ``step`` does not raise and returns a finite
:class:`~trackmpc.interfaces.Command` inside the amplitude limit and within one increment of the
previous command (:func:`trackmpc.model.limits.command_violations`; stops are not exempt);
``reset()`` and the same measurements give bit-identical commands; ``reset`` does not raise;
``name`` is a non-empty str.  A factory (or registered name) is built with a deterministic clock,
one microsecond per reading, so deadline accounting cannot make the determinism check depend on
the machine's load; a ready controller keeps its own clock.  The cases are made in
:mod:`trackmpc.control.check_cases`; the report types (:class:`CheckReport`, :class:`Violation`,
:class:`ViolationKind`) are defined in :mod:`trackmpc.control.check_report`, importable here.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from trackmpc.control.check_cases import _AFTER, _BEFORE, _DURING, _fault_cases, _fuzz
from trackmpc.control.check_report import CheckReport, Violation, ViolationKind
from trackmpc.errors import ControllerCheckError, InvalidParameterError
from trackmpc.interfaces import Command, Measurement
from trackmpc.model.kinematics import ICR, Integrator, discrete_step, wrap_angle
from trackmpc.model.limits import VIOLATION_TOL_MPS, InputLimits, command_violations
from trackmpc.model.vehicle import VehicleParams
from trackmpc.reference import Reference

__all__ = ["CheckReport", "Violation", "ViolationKind", "check_controller", "default_reference"]

#: Extra nominal steps past the end of the reference (the end-of-path stop).
_PAST_END_STEPS = 20


class _TickClock:
    """A deterministic monotonic clock: each reading is one microsecond after the last."""

    def __init__(self) -> None:
        self._t = 0.0

    def __call__(self) -> float:
        self._t += 1e-6
        return self._t


def default_reference() -> Reference:
    """The reference the checks drive along when none is given: a 3 m straight into a 90 deg
    left arc of radius 2.5 m, at 0.4 m/s from rest."""
    from trackmpc.reference import shape_waypoints

    straight = shape_waypoints("straight", length_m=3.0)
    arc = shape_waypoints("arc", radius_m=2.5, angle_rad=math.pi / 2, origin_m=(3.0, 0.0))
    return Reference.from_waypoints(np.vstack([straight, arc[1:]]), 0.4)


# -- building the controller ------------------------------------------------------------------
def _build(
    target: Any,
    reference: Reference | None,
    vehicle: VehicleParams | None,
    limits: InputLimits | None,
) -> tuple[Any, Reference, InputLimits, float, VehicleParams]:
    """(controller, the reference to drive, the limits to check, control period, vehicle)."""
    from trackmpc.control.registry import ControllerContext, resolve

    if hasattr(target, "step") and not isinstance(target, type):
        ref = reference if reference is not None else getattr(target, "reference", None)
        lim = limits if limits is not None else getattr(target, "limits", None)
        period = float(getattr(target, "period_s", 0.1))
        if not isinstance(ref, Reference):
            ref = default_reference()
        veh = vehicle if vehicle is not None else getattr(target, "vehicle", None)
        return (
            target,
            ref,
            lim if isinstance(lim, InputLimits) else InputLimits(),
            period,
            veh if isinstance(veh, VehicleParams) else VehicleParams(),
        )
    vehicle = vehicle if vehicle is not None else VehicleParams()
    ref = reference if reference is not None else default_reference()
    lim = limits if limits is not None else InputLimits()
    context = ControllerContext(
        vehicle=vehicle,
        reference=ref,
        limits=lim,
        period_s=vehicle.control_period_s,
        clock=_TickClock(),
    )
    if isinstance(target, str):
        controller = resolve(target).factory(context, {})
    elif callable(target):
        controller = getattr(target, "from_context", target)(context)
    else:
        raise InvalidParameterError(
            f"check_controller: controller_or_factory = {target!r} is "
            "not allowed: it must be a controller, a factory(context) "
            "or a registered name"
        )
    return controller, ref, lim, vehicle.control_period_s, vehicle


# -- the measurement sequences --------------------------------------------------------------
def _nominal_run(
    controller: Any,
    reference: Reference,
    period: float,
    steps: int,
    vehicle: VehicleParams,
    limits: InputLimits,
) -> tuple[list[Measurement], list[Any]]:
    """Closed loop on the ideal plant: the clean measurements and what ``step`` returned."""
    s0 = reference.sample(reference.start_time_s)
    pose = np.array([float(s0.x_m), float(s0.y_m), float(s0.theta_rad)])
    icr = ICR.ideal(vehicle.track_gauge_m)
    u = np.zeros(2)
    measurements, outputs = [], []
    for k in range(steps):
        m = Measurement(
            t_s=k * period,
            x_m=float(pose[0]),
            y_m=float(pose[1]),
            theta_rad=float(wrap_angle(pose[2])),
            v_sl_mps=float(u[0]),
            v_sr_mps=float(u[1]),
            z_m=0.0,
            position_sigma_m=0.01,
        )
        measurements.append(m)
        out = _safe_step(controller, m)
        outputs.append(out)
        if isinstance(out, Command) and np.all(np.isfinite(out.u)):
            u = np.clip(out.u, -limits.max_speed_mps, limits.max_speed_mps)
        pose = discrete_step(pose, u, icr, period, integrator=Integrator.RK4)
    return measurements, outputs


# -- judging ---------------------------------------------------------------------------------
def _safe_step(controller: Any, m: Any) -> Any:
    try:
        return controller.step(m)
    except Exception as exc:  # recorded as a violation
        return exc


def _judge(
    case: str, outputs: list[Any], limits: InputLimits, initial: np.ndarray
) -> tuple[list[Violation], np.ndarray]:
    """Violations of one case and the commands the vehicle would have applied (n, 2)."""
    violations: list[Violation] = []
    applied, last = [], np.asarray(initial, dtype=float)
    for k, out in enumerate(outputs):
        if isinstance(out, Exception):
            violations.append(
                Violation(
                    case, k, ViolationKind.RAISED, f"step() raised {type(out).__name__}: {out}"
                )
            )
        elif not isinstance(out, Command):
            violations.append(
                Violation(
                    case,
                    k,
                    ViolationKind.NOT_A_COMMAND,
                    f"step() returned {type(out).__name__}, not a Command",
                )
            )
        else:
            try:
                last = np.asarray(out.u, dtype=float).reshape(2)
            except (TypeError, ValueError) as exc:
                violations.append(
                    Violation(
                        case,
                        k,
                        ViolationKind.NOT_A_COMMAND,
                        f"Command.u is not two numbers ({exc})",
                    )
                )
        applied.append(last)  # a failed step leaves the previous command applied
    u = np.array(applied).reshape(-1, 2)
    bad = command_violations(u, limits, initial)
    previous = np.vstack([np.asarray(initial, dtype=float).reshape(1, 2), u[:-1]])
    for row in np.nonzero(bad)[0]:
        violations.append(
            Violation(
                case, int(row), ViolationKind.LIMITS, _limit_detail(u[row], previous[row], limits)
            )
        )
    return violations, u


def _limit_detail(u: np.ndarray, previous: np.ndarray, limits: InputLimits) -> str:
    """Why :func:`command_violations` flagged ``u`` (for the message only)."""
    with np.errstate(invalid="ignore"):
        if not np.all(np.isfinite(u)):
            return f"command {u.tolist()} is not finite"
        if np.any(np.abs(u) > limits.max_speed_mps + VIOLATION_TOL_MPS):
            return f"command {u.tolist()} exceeds the amplitude limit {limits.max_speed_mps} m/s"
        return (
            f"command {u.tolist()} is more than {limits.max_increment_mps} m/s from the "
            f"previous {previous.tolist()}"
        )


def _run_case(
    controller: Any,
    case: str,
    sequence: list[Any],
    limits: InputLimits,
    last_command: np.ndarray | None = None,
) -> tuple[list[Violation], list[Any]]:
    try:
        if last_command is None:
            controller.reset()
        else:
            controller.reset(last_command)
    except Exception as exc:  # recorded as a violation
        return [
            Violation(
                case, -1, ViolationKind.RESET_RAISED, f"reset() raised {type(exc).__name__}: {exc}"
            )
        ], []
    outputs = [_safe_step(controller, m) for m in sequence]
    initial = np.zeros(2) if last_command is None else np.asarray(last_command, dtype=float)
    return _judge(case, outputs, limits, initial)[0], outputs


def _determinism(case: str, first: list[Any], second: list[Any]) -> list[Violation]:
    for k, (a, b) in enumerate(zip(first, second)):
        ua = a.u if isinstance(a, Command) else None
        ub = b.u if isinstance(b, Command) else None
        same = (ua is None and ub is None and type(a) is type(b)) or (
            ua is not None and ub is not None and np.array_equal(ua, ub, equal_nan=True)
        )
        if not same:
            return [
                Violation(
                    case,
                    k,
                    ViolationKind.NONDETERMINISTIC,
                    f"after reset() the same measurements gave {_show(b)} instead of {_show(a)}",
                )
            ]
    return []


def _show(out: Any) -> str:
    return repr(out.u.tolist()) if isinstance(out, Command) else type(out).__name__


def check_controller(
    controller_or_factory: Any,
    *,
    reference: Reference | None = None,
    vehicle: VehicleParams | None = None,
    limits: InputLimits | None = None,
    seed: int = 0,
    fuzz_steps: int = 120,
    raise_on_failure: bool = True,
) -> CheckReport:
    """Drive a controller through the safety contract (module docstring).

    Parameters
    ----------
    controller_or_factory : Controller, callable or str
        A controller instance, a ``factory(context)`` (a class with ``from_context`` or taking a
        :class:`~trackmpc.control.registry.ControllerContext`), or a registered controller name.
    reference : Reference, optional
        The path to drive (default: the controller's own, else :func:`default_reference`).
    vehicle : VehicleParams, optional
        For a factory: the vehicle it is built for (default Table 1).
    limits : InputLimits, optional
        The limits to check against (default: the controller's ``limits``, else Table 2).
    seed : int
        Seed of the fuzz case.
    fuzz_steps : int
        Length of the fuzz case (control periods).
    raise_on_failure : bool
        Raise :class:`~trackmpc.errors.ControllerCheckError` listing every violation (default);
        otherwise return the report either way.

    Returns
    -------
    CheckReport

    Raises
    ------
    ControllerCheckError
        When a violation was found and ``raise_on_failure`` is true (``.report`` holds it).
    """
    controller, ref, lim, period, veh = _build(controller_or_factory, reference, vehicle, limits)
    name = getattr(controller, "name", None)
    violations: list[Violation] = []
    if not isinstance(name, str) or not name:
        violations.append(
            Violation(
                "name", -1, ViolationKind.NAME, f"name is {name!r}; it must be a non-empty str"
            )
        )
    steps = max(
        math.ceil(ref.duration_s / period) + _PAST_END_STEPS, fuzz_steps, _BEFORE + _DURING + _AFTER
    )
    cases = ["nominal"]
    try:
        controller.reset()
    except Exception as exc:  # recorded as a violation
        violations.append(
            Violation(
                "nominal",
                -1,
                ViolationKind.RESET_RAISED,
                f"reset() raised {type(exc).__name__}: {exc}",
            )
        )
    nominal, outputs = _nominal_run(controller, ref, period, steps, veh, lim)
    violations += _judge("nominal", outputs, lim, np.zeros(2))[0]
    total = len(nominal)
    replay, replay_out = _run_case(controller, "nominal replay", nominal, lim)
    cases.append("nominal replay")
    violations += replay + _determinism("nominal replay", outputs, replay_out)
    total += len(nominal)
    for case, sequence in _fault_cases(nominal):
        found, _ = _run_case(controller, case, sequence, lim)
        violations += found
        cases.append(case)
        total += len(sequence)
    fuzzed = _fuzz(nominal[:fuzz_steps], np.random.default_rng(seed))
    first_found, first = _run_case(controller, "fuzz", fuzzed, lim)
    again_found, again = _run_case(controller, "fuzz replay", fuzzed, lim)
    violations += first_found + again_found + _determinism("fuzz replay", first, again)
    cases += ["fuzz", "fuzz replay"]
    total += 2 * len(fuzzed)
    last = np.array([0.5, -0.5]) * lim.max_speed_mps
    found, _ = _run_case(controller, "reset(last_command)", nominal[:_BEFORE], lim, last)
    violations += found
    cases.append("reset(last_command)")
    total += _BEFORE
    report = CheckReport(
        name=name if isinstance(name, str) else repr(name),
        cases=tuple(cases),
        steps=total,
        violations=tuple(violations),
    )
    if raise_on_failure and not report.passed:
        raise ControllerCheckError(report)
    return report
