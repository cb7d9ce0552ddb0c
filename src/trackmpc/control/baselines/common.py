"""What the baseline trackers share: their config base, the controller base and the errors.

Every baseline is a :class:`~trackmpc.control.supervisor.controller.SupervisedController` around
its own :class:`~trackmpc.control.supervisor.controller.TrackingLaw`, so it has the NMPC's
measurement screen, dead reckoning, reference clock, end-of-path stop, fallbacks and limits. A law
computes a body command ``(v, omega)`` (m/s, rad/s);
:class:`~trackmpc.control.supervisor.shaping.TrackShaper` (turning-radius limit, ideal or
slip-corrected ICR inversion, curvature-preserving amplitude scaling) turns it into track speeds,
and the supervisor applies the increment limit.

Errors against the reference (REP 103 frames: x forward, y left), with ``p`` the pose estimate
and ``p_r`` the reference point the step tracks (time-indexed, ``tau``):

* along-track lag ``e_along = cos(theta_r) (x_r - x) + sin(theta_r) (y_r - y)``: how far the
  vehicle is behind the reference point along the reference heading (m, > 0 behind);
* vehicle-frame errors (Kanayama et al. 1990)::

      e_x =  cos(theta) (x_r - x) + sin(theta) (y_r - y)
      e_y = -sin(theta) (x_r - x) + cos(theta) (y_r - y)
      e_theta = wrap(theta_r - theta)

The along-track speed loop of pure pursuit and Stanley keeps them on the schedule::

    v = clip(v_r + k_along e_along, 0, v_max)

Why textbook pure pursuit and Stanley need it: docs/controller-notes.md.
"""

from __future__ import annotations

import logging
import math
import warnings
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any, ClassVar, cast

import numpy as np

from trackmpc._validate import NON_NEGATIVE, POSITIVE, Maybe, Text, config_with, param
from trackmpc.control.law import Clock, LawOutput, Situation
from trackmpc.control.supervisor.config import SupervisorConfig
from trackmpc.control.supervisor.controller import SupervisedController
from trackmpc.control.supervisor.shaping import TrackShaper
from trackmpc.errors import InvalidParameterError
from trackmpc.model.kinematics import wrap_angle
from trackmpc.model.limits import InputLimits
from trackmpc.model.vehicle import VehicleParams
from trackmpc.reference import Reference, ReferenceSample

__all__ = [
    "BaselineConfig",
    "BaselineController",
    "BaselineLaw",
    "BodyCommandLaw",
    "along_track_lag_m",
    "feedforward",
    "scheduled_speed",
    "vehicle_frame_errors",
]

_LOG = logging.getLogger(__name__)


@dataclass(frozen=True, kw_only=True)
class BaselineConfig(SupervisorConfig):
    """Settings every baseline shares (the supervisor's are inherited).

    Parameters
    ----------
    name : str
        Label used in logs and result tables (a baseline's default: its registered name).
    min_turn_radius_m : float or None
        R_min of the turning-radius limit (m); None derives it from the controller's vehicle
        (:func:`trackmpc.control.supervisor.shaping.min_turn_radius_m`: B/2 = 0.34 m for the Table 1
        vehicle, the turn whose inner track stands still; larger when the vehicle the controller
        is given carries a payload its drives cannot turn tighter).
    turn_speed_floor_mps : float
        v_floor of the turning-radius limit (m/s): 0 forbids turning on the spot (a pivot is the
        turn with the largest resistance moment, Eq. 2).
    """

    name: str = param("baseline", Text())
    min_turn_radius_m: float | None = param(None, Maybe(POSITIVE, "derived from the vehicle"))
    turn_speed_floor_mps: float = param(0.0, NON_NEGATIVE)


def along_track_lag_m(pose: np.ndarray, ref: ReferenceSample) -> float:
    """How far the vehicle is behind the reference point along its heading (m; module
    docstring)."""
    th = float(ref.theta_rad)
    return math.cos(th) * (float(ref.x_m) - pose[0]) + math.sin(th) * (float(ref.y_m) - pose[1])


def vehicle_frame_errors(pose: np.ndarray, ref: ReferenceSample) -> tuple[float, float, float]:
    """``(e_x, e_y, e_theta)`` of the reference pose in the vehicle frame (m, m, rad)."""
    dx, dy = float(ref.x_m) - pose[0], float(ref.y_m) - pose[1]
    c, s = math.cos(pose[2]), math.sin(pose[2])
    return c * dx + s * dy, -s * dx + c * dy, float(wrap_angle(float(ref.theta_rad) - pose[2]))


def scheduled_speed(
    pose: np.ndarray, ref: ReferenceSample, k_along_per_s: float, max_speed_mps: float
) -> float:
    """The along-track speed loop ``clip(v_r + k_along e_along, 0, v_max)`` (m/s)."""
    v = float(ref.speed_mps) + k_along_per_s * along_track_lag_m(pose, ref)
    return min(max(v, 0.0), max_speed_mps)


def feedforward(shaper: TrackShaper, ref: ReferenceSample, slip_k: np.ndarray) -> np.ndarray:
    """The curvature feed-forward ``(v_r, v_r kappa_r)`` as track speeds, shape (2,): the
    baselines' fallback when their law fails."""
    v_r = float(ref.speed_mps)
    return shaper.track_speeds(v_r, v_r * float(ref.curvature_per_m), slip_k)


class BaselineLaw:
    """What every baseline law holds: its config, the reference, the shaper, the limits and the
    control period (the arguments of ``BaselineController.law_class``).

    Parameters
    ----------
    config : BaselineConfig
    reference : Reference
    shaper : TrackShaper
    limits : InputLimits
    period_s : float
        Control period (s).
    """

    def __init__(
        self,
        config: Any,
        reference: Reference,
        shaper: TrackShaper,
        limits: InputLimits,
        period_s: float,
    ) -> None:
        self.config = config
        self.reference = reference
        self.shaper = shaper
        self.limits = limits
        self.period_s = float(period_s)

    def reset(self) -> None:
        """Nothing to forget (a law with state overrides this)."""

    def set_reference(self, reference: Reference) -> None:
        """Track ``reference`` from the next step on (a law that derives data from the path
        overrides this and calls it)."""
        self.reference = reference


class BodyCommandLaw(BaselineLaw):
    """A tracking law that computes a body command ``(v, omega)`` from the situation and the
    reference sample at ``tau``; the shaper makes it track speeds.

    Subclasses implement :meth:`body_command`.  The fallback is the curvature feed-forward
    ``(v_r, v_r kappa_r)`` through the same shaper; an exception in the law is the fault
    ``law_exception`` (the supervisor then uses the shifted plan or the fallback).
    """

    def body_command(self, situation: Situation, ref: ReferenceSample) -> tuple[float, float]:
        """``(v, omega)`` (m/s, rad/s) for this step."""
        raise NotImplementedError

    def compute(self, situation: Situation) -> LawOutput:
        """Track speeds for this step (the supervisor's :class:`TrackingLaw` protocol)."""
        ref = self.reference.sample(situation.tau_s)
        fallback = feedforward(self.shaper, ref, situation.slip_k)
        try:
            v, omega = self.body_command(situation, ref)
        except Exception as exc:  # a law error is a fault, not a crash
            _LOG.warning("%s raised %s", type(self).__name__, exc)
            return LawOutput(u=None, fallback=fallback, faults=["law_exception"])
        return LawOutput(u=self.shaper.track_speeds(v, omega, situation.slip_k), fallback=fallback)


class BaselineController(SupervisedController):
    """A baseline tracking law inside the supervisor (module docstring).

    Subclasses set ``config_class`` and ``law_class``.

    Parameters
    ----------
    vehicle : VehicleParams
        What the controller knows of the vehicle.
    config : BaselineConfig, optional
        The law's configuration (default: its class's defaults).
    reference : Reference
        The trajectory to track (the order of every controller: vehicle, config, reference;
        the earlier ``(vehicle, reference, config)`` still works and warns).
    limits : InputLimits, optional
        Amplitude and increment limits (default: Table 2).
    period_s : float, optional
        Control period (s); default and only allowed value: the vehicle's.
    clock : callable, optional
        Monotonic clock in seconds (default ``time.perf_counter``).
    """

    config_class: ClassVar[type[BaselineConfig]] = BaselineConfig
    law_class: ClassVar[type[Any]] = BodyCommandLaw

    def __init__(
        self,
        vehicle: VehicleParams,
        config: Any = None,
        reference: Reference | None = None,
        *,
        limits: InputLimits | None = None,
        period_s: float | None = None,
        clock: Clock | None = None,
    ) -> None:
        if isinstance(config, Reference) and not isinstance(reference, Reference):
            warnings.warn(
                f"{type(self).__name__}(vehicle, reference, config) is the earlier argument "
                "order: write (vehicle, config, reference), the order of every controller",
                DeprecationWarning,
                stacklevel=2,
            )
            config, reference = reference, config
        config = config if config is not None else self.config_class()
        if not isinstance(config, self.config_class):
            raise InvalidParameterError(
                f"config = {config!r} is not allowed: it must be a {self.config_class.__name__}"
            )
        limits = limits if limits is not None else InputLimits()
        period = period_s if period_s is not None else getattr(vehicle, "control_period_s", 0.1)

        def baseline_law(sup: SupervisedController) -> Any:
            self.shaper = TrackShaper.for_vehicle(
                vehicle,
                limits.max_speed_mps,
                config.min_turn_radius_m,
                config.turn_speed_floor_mps,
                sup.slip_map,
            )
            return self.law_class(config, sup.reference, self.shaper, limits, period)

        # the supervisor rejects a missing reference (InvalidParameterError)
        super().__init__(
            vehicle, config, cast(Reference, reference), baseline_law, limits, period, clock=clock
        )

    @classmethod
    def configure(cls, params: Mapping[str, Any] | None = None) -> Any:
        """The default configuration with ``params`` applied (an unknown key is an error that
        lists the known ones)."""
        base = cls.config_class()
        return config_with(base, dict(params or {}), base.name)

    @classmethod
    def from_context(cls, context: Any, **params: Any) -> BaselineController:
        """Build for a :class:`~trackmpc.control.registry.ControllerContext` with config
        ``params``."""
        return cls(
            context.vehicle,
            cls.configure(params),
            context.reference,
            limits=context.limits,
            period_s=context.period_s,
            clock=context.clock,
        )
