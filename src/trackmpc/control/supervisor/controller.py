"""The part of every tracking controller that is not the tracking law: the safety supervisor.

A :class:`SupervisedController` turns one :class:`~trackmpc.interfaces.Measurement` into one
:class:`~trackmpc.interfaces.Command` every control period around a :class:`TrackingLaw` (the
NMPC of :mod:`trackmpc.control.nmpc.controller` or a baseline of :mod:`trackmpc.control.baselines`):

1. screen the measurement (:mod:`trackmpc.control.supervisor.screen`); a missing or rejected pose
   is replaced by dead reckoning with the slip-corrected model for at most
   ``dead_reckoning_limit_s``, then the vehicle is brought to a controlled stop;
2. with ``slip_estimation``, feed the sample to the slip estimator (the paper's LM window,
   Sec. 2.2, or the EKF) and hand its k1..k6 to the law (``estimator_guard``: only those that pass
   :mod:`trackmpc.estimation.guard`);
3. keep the reference clock, detect the end of the path and supervise the tracking
   (:mod:`trackmpc.control.supervisor.tracking_loss`);
4. ask the law for track speeds; when it fails or overruns the deadline, use the shifted previous
   plan, else the law's fallback, else stop (and stop after ``fallback_limit_s`` open loop);
5. shape every command, stops included, into the amplitude (Eq. 21) and increment (Eq. 22)
   limits relative to the previous command, and report everything.

Reference clock: as in the paper, step k tracks the reference at ``t0 + k * Ts`` (s);
:mod:`trackmpc.control.supervisor.reference_clock` follows the vehicle while it stops and re-syncs
when the reference point is more than ``resync_distance_m`` away. At the end of the path the
controller decelerates to rest and holds zero (``END_OF_PATH``) until :meth:`reset`. A reference
that reverses is rejected at construction. Durations come from the ``clock`` given at
construction (default :func:`time.perf_counter`).

The fault names and their meanings, and each step in full: docs/controller-notes.md.
"""

from __future__ import annotations

import logging
import math
import time
from collections.abc import Callable
from typing import cast

import numpy as np

from trackmpc._validate import InstanceOf, check
from trackmpc.control.law import Clock, LawOutput, Situation, TrackingLaw
from trackmpc.control.supervisor.config import SupervisorConfig
from trackmpc.control.supervisor.dead_reckoning import DeadReckoner
from trackmpc.control.supervisor.delay import (
    DelaySource,
    advance_fix,
    at_fix_epoch,
    fix_age_s,
)
from trackmpc.control.supervisor.estimate import build_estimator, estimator_sample, guarded_update
from trackmpc.control.supervisor.plan_memory import PlanMemory, fallback_input
from trackmpc.control.supervisor.pose_input import (
    EMPTY_MEASUREMENT,
    antenna_to_centre,
    heading_spread,
    prediction_dt,
    rtk_fixed,
)
from trackmpc.control.supervisor.reference_clock import ReferenceClock, check_drivable_forwards
from trackmpc.control.supervisor.screen import (
    MeasurementScreen,
    ScreenResult,
    stop_command,
)
from trackmpc.control.supervisor.step_state import (
    PathProgress,
    StepContext,
    SupervisorState,
    path_progress,
    shaped_command,
)
from trackmpc.control.supervisor.tracking_loss import (
    TrackingLossMonitor,
    TrackingLossReaction,
    slow_down,
)
from trackmpc.errors import InvalidParameterError
from trackmpc.estimation.guard import path_turning_ratio
from trackmpc.estimation.lm import SlipEstimator
from trackmpc.interfaces import Command, Measurement, Status
from trackmpc.model.limits import InputLimits
from trackmpc.model.slip_map import SlipMap
from trackmpc.model.vehicle import VehicleParams
from trackmpc.reference import Reference

__all__ = [
    "SupervisedController",
]

_LOG = logging.getLogger(__name__)

_OWNER = "SupervisedController"


class SupervisedController:
    """A tracking law inside the safety supervisor (module docstring).

    Parameters
    ----------
    vehicle : VehicleParams
        What the controller knows of the vehicle (gauge, contact length, control period).
    config : SupervisorConfig
        Supervisor settings (a law's config derives from it).
    reference : Reference
        The trajectory to track.
    law : TrackingLaw or callable
        Computes the track speeds from the pose estimate; or ``law(supervisor) -> TrackingLaw``,
        called at the end of construction, for a law built from the supervisor's parts (slip
        map, clock).  A missing law (None, or an object without ``compute``) is an error here,
        not an emergency stop at every step.
    limits : InputLimits
        Amplitude and increment limits every command respects.
    period_s : float
        Control period (s); must equal ``vehicle.control_period_s``.
    estimator : SlipEstimator, optional
        The slip estimator to use (built from ``config.estimator`` when ``slip_estimation`` is on
        and none is given: :func:`build_estimator`); inject one to study or fault it.
    clock : callable, optional
        Monotonic clock in seconds (default ``time.perf_counter``).
    """

    def __init__(
        self,
        vehicle: VehicleParams,
        config: SupervisorConfig,
        reference: Reference,
        law: TrackingLaw | Callable[[SupervisedController], TrackingLaw],
        limits: InputLimits,
        period_s: float,
        *,
        estimator: SlipEstimator | None = None,
        clock: Clock | None = None,
    ) -> None:
        check(_OWNER, "vehicle", vehicle, InstanceOf(VehicleParams))
        check(_OWNER, "reference", reference, InstanceOf(Reference))
        check(_OWNER, "config", config, InstanceOf(SupervisorConfig))
        if abs(period_s - vehicle.control_period_s) > 1e-12:
            raise InvalidParameterError(
                f"{type(config).__name__} period_s = {period_s} is not allowed: it must equal "
                f"the vehicle's control period {vehicle.control_period_s} s"
            )
        self.vehicle = vehicle
        self.config = config
        self.reference = reference
        check_drivable_forwards(reference, config.max_reference_heading_step_rad)
        self.slip_map = SlipMap(
            track_gauge_m=vehicle.track_gauge_m, contact_length_m=vehicle.contact_length_m
        )
        self._dead_reckon = DeadReckoner(self.slip_map)
        self._period = float(period_s)
        if estimator is None and config.slip_estimation:
            estimator = build_estimator(self.slip_map, config.estimator)
        self._estimator = estimator if config.slip_estimation else None
        self._screen = MeasurementScreen(config.screen, self._period, limits.max_speed_mps)
        self._follow(reference)
        self._limits = limits
        self._deadline = config.deadline_s if config.deadline_s is not None else self._period
        self._clock: Clock = clock if clock is not None else time.perf_counter
        self._state = self._new_state()
        built = law(self) if callable(law) and not hasattr(law, "compute") else law
        if not callable(getattr(built, "compute", None)):
            raise InvalidParameterError(
                f"law = {built!r} is not allowed: a TrackingLaw (compute(situation) -> "
                "LawOutput, reset()) or a function of the supervisor returning one is needed"
            )
        self._law: TrackingLaw = cast(TrackingLaw, built)
        self._speed_limit: float | None = None

    @property
    def law(self) -> TrackingLaw:
        """The tracking law this supervisor runs."""
        return self._law

    @property
    def name(self) -> str:
        """The controller's label (its configuration's name)."""
        return self.config.name

    @property
    def limits(self) -> InputLimits:
        """The amplitude and increment limits every command respects."""
        return self._limits

    @property
    def period_s(self) -> float:
        """Control period (s)."""
        return self._period

    def _new_state(self) -> SupervisorState:
        return SupervisorState()

    # -- public ---------------------------------------------------------------------------
    def reset(self, last_command: np.ndarray | None = None) -> None:
        """Restart at the beginning of the reference (estimator, law and history cleared).

        ``last_command`` is the command currently applied (m/s, shape (2,)), from which the next
        commands are rate-limited; non-finite entries count as 0 and it is clipped to the
        amplitude limits.
        """
        self._state = self._new_state()
        self._clock_ref.reset()
        if last_command is not None:
            last = np.asarray(last_command, dtype=float).reshape(2)
            vmax = self._limits.max_speed_mps
            self._state.last_u = np.clip(np.where(np.isfinite(last), last, 0.0), -vmax, vmax)
        self._screen.reset()
        self._tracking.reset()
        self._law.reset()
        if self._estimator is not None:
            self._estimator.reset()

    def set_reference(self, reference: Reference) -> None:
        """Track a new path from the next step on, like Nav2's ``setPlan``.

        Kept: the slip estimate, the command being applied (the next one is rate-limited from
        it), the pose estimate and the measurement screen (no second start-up gate), the law's
        warm start and offset integral.  New: the reference clock starts at the new path's
        beginning -- a path that starts far from the vehicle is handled as at a new start, by
        the clock's re-sync rules -- and the end-of-path, tracking-loss and fallback-plan state
        of the old path are cleared.

        Raises
        ------
        InvalidParameterError
            For something that is not a Reference, or a law that cannot take a new path.
        InvalidReferenceError
            For a path that reverses (a cusp), as at construction.
        """
        check(_OWNER, "reference", reference, InstanceOf(Reference))
        check_drivable_forwards(reference, self.config.max_reference_heading_step_rad)
        law_update = getattr(self._law, "set_reference", None)
        if law_update is not None:
            law_update(reference)
        elif hasattr(self._law, "reference"):  # a user's law that keeps the path as attribute
            self._law.reference = reference
        else:
            raise InvalidParameterError(
                f"the tracking law {type(self._law).__name__} takes no new path: give it a "
                "set_reference(reference) method (or a 'reference' attribute)"
            )
        self._follow(reference)
        st = self._state
        st.finished = False
        st.plan = PlanMemory()
        st.fallback_s = 0.0
        st.notes.append("reference_replaced")

    def _follow(self, reference: Reference) -> None:
        """What depends on the path: the tracking-loss monitor, the guard's turning ratio (unless
        configured) and the reference clock -- at construction and for every new path."""
        cfg = self.config
        self.reference = reference
        self._tracking = TrackingLossMonitor(
            reference,
            cfg.tracking_loss_cross_track_m,
            cfg.tracking_loss_heading_rad,
            cfg.tracking_loss_time_s,
            cfg.resync_window_m,
        )
        self._guard_ratio = (
            cfg.guard_turning_ratio
            if cfg.guard_turning_ratio is not None
            else path_turning_ratio(reference.curvature_per_m, self.vehicle.track_gauge_m)
        )
        self._clock_ref = ReferenceClock(
            reference, self._period, cfg.resync_distance_m, cfg.resync_window_m
        )

    def set_speed_limit(self, speed_mps: float | None) -> None:
        """Cap the track speeds at ``speed_mps`` (m/s) from the next step on, like Nav2's
        speed limit; None lifts it.  Both tracks are scaled by one factor, so the turn the law
        asked for is kept; the change reaches the command within the increment limit.  The
        limit holds across :meth:`reset` and :meth:`set_reference`."""
        if speed_mps is not None and not (
            isinstance(speed_mps, (int, float)) and math.isfinite(speed_mps) and speed_mps > 0
        ):
            raise InvalidParameterError(
                f"speed limit = {speed_mps!r} is not allowed: it must be a speed > 0 m/s, or "
                "None to lift it"
            )
        self._speed_limit = None if speed_mps is None else float(speed_mps)

    @property
    def speed_limit_mps(self) -> float | None:
        """The runtime speed limit on the track speeds (m/s), None without one."""
        return self._speed_limit

    @property
    def estimator(self) -> SlipEstimator | None:
        """The slip estimator (None without slip estimation); for diagnostics, do not mutate."""
        return self._estimator

    @property
    def slip_k(self) -> np.ndarray:
        """The slip parameters k1..k6 in use (zeros without estimation)."""
        return self._estimator.k.copy() if self._estimator is not None else np.zeros(6)

    @property
    def speed_scale(self) -> float:
        """The tracks' effective speed scale s in use: the estimator's when it estimates one
        (the EKF with ``speed_scale``), else 1 (Eq. 5 alone)."""
        scale = getattr(self._estimator, "speed_scale", None)
        return float(scale) if scale is not None else 1.0

    @property
    def slip_k_std(self) -> np.ndarray:
        """Standard deviation of k1..k6 (m) from an estimator that tracks its covariance (the
        EKF), else NaN; shape (6,)."""
        std = getattr(self._estimator, "k_std", None)
        return np.asarray(std, dtype=float).copy() if std is not None else np.full(6, math.nan)

    @property
    def reference_time_s(self) -> float:
        """Reference time the next step will track (s) (module docstring: reference clock)."""
        return self._clock_ref.time_s

    def step(self, measurement: Measurement) -> Command:
        """One control step.  Never raises for sensor data; always returns a safe command."""
        start = self._clock()
        try:
            command = self._step(measurement, start)
        except Exception as exc:  # the vehicle must get a command regardless
            _LOG.exception("controller step failed; commanding a controlled stop")
            command = self._emergency(start, f"internal_error:{type(exc).__name__}")
        self._state.last_u = command.u
        self._state.step_index += 1
        if self._state.pose_t_s is not None and self.config.delay_source is DelaySource.MEASURED:
            self._state.history.record(self._state.pose_t_s, command.u)
        try:
            st = self._state
            if self._clock_ref.advance(command.status, st.pose, st.finished):
                st.notes.append("reference_resynced")
        except Exception:  # keep the clock running as in the paper
            _LOG.exception("reference clock update failed; advancing by one period")
            self._clock_ref.tick()
        return command

    # -- the step: screen -> pose -> estimate -> law -> shape -> command --------------------
    def _step(self, m: Measurement, start: float) -> Command:
        st, cfg = self._state, self.config
        ctx = StepContext(
            start_s=start,
            deadline_at_s=start + self._deadline,
            tau_s=self.reference_time_s,
            faults=st.notes,
        )
        st.notes = []
        m, screen, predicted, dt = self._screen_stage(m, ctx)
        if isinstance(m, Measurement):
            ctx.encoder_mps = np.array([m.v_sl_mps, m.v_sr_mps], dtype=float)
        fixed = screen.full_fix and isinstance(m, Measurement) and rtk_fixed(m)
        if screen.full_fix and cfg.delay_source is DelaySource.MEASURED:
            age = fix_age_s(m)
            if age is not None:
                st.fix_age_s = age
        pose = self._pose_stage(m, screen, predicted, fixed, ctx)
        ctx.slip_k = self.slip_k  # the estimate of this step, held once from here on
        ctx.speed_scale = self.speed_scale
        if pose is None:
            if st.finished:
                return self._finish(ctx)
            if st.pose is None:  # no pose yet (start-up): hold still, nothing to recover from
                return self._stop(ctx, None)
            ctx.faults.append("no_usable_pose")
            return self._stop(ctx, "no_usable_pose")
        path = path_progress(st, self.reference, pose, ctx.tau_s, cfg.end_of_path_tolerance_m)
        if path is PathProgress.FINISHED:
            return self._finish(ctx)
        lost = self._tracking.update(pose, ctx.tau_s, dt)
        if lost:
            ctx.faults.append("tracking_lost")
            if cfg.tracking_loss_reaction is TrackingLossReaction.STOP:
                return self._stop(ctx, "tracking_lost")
        return self._track(
            pose,
            ctx,
            dead_reckoning=not screen.full_fix,
            lost=lost,
            rtk_fixed=fixed,
            reference_ended=path is PathProgress.REFERENCE_ENDED,
        )

    def _screen_stage(
        self, m: Measurement, ctx: StepContext
    ) -> tuple[Measurement, ScreenResult, np.ndarray | None, float]:
        """The measurement at the body centre, screened against the dead-reckoned pose:
        ``(measurement, screen result, predicted pose or None, time since the pose (s))``."""
        st, cfg = self._state, self.config
        if cfg.lever_arm_compensation:
            m = antenna_to_centre(m, self.vehicle.gnss_antenna_m, st.pose, st.attitude)
        dt = prediction_dt(m, st.pose_t_s, self._period, cfg.screen.timestamp_jump_factor)
        predicted = None
        if st.pose is not None:  # with the estimate of the last step
            predicted = self._dead_reckon(
                st.pose, st.last_u, self.slip_k, st.attitude, dt, self.speed_scale
            )
        screen = self._screen.screen(
            m if isinstance(m, Measurement) else EMPTY_MEASUREMENT,
            predicted,
            st.last_u,
            heading_spread(self.slip_map, st.last_u, dt),
        )
        if screen.fresh:
            st.pose_t_s = float(m.t_s)
        elif st.pose_t_s is not None:
            st.pose_t_s += dt
        ctx.faults.extend(screen.faults)
        if not isinstance(m, Measurement):
            ctx.faults.append("measurement_invalid")
        if "timestamp_resynced" in screen.faults and self._estimator is not None:
            self._estimator.restart()  # its window / last sample holds the old time base
        if screen.attitude is not None:
            st.attitude = screen.attitude
        return m, screen, predicted, dt

    def _pose_stage(
        self,
        m: Measurement,
        screen: ScreenResult,
        predicted: np.ndarray | None,
        fixed: bool,
        ctx: StepContext,
    ) -> np.ndarray | None:
        """The pose this step tracks from: a full fix (which also feeds the estimator), else
        the screened or dead-reckoned pose within the dead-reckoning limit; None when there
        is no usable pose (the last estimate is kept in the state)."""
        st, cfg = self._state, self.config
        if screen.full_fix:
            pose = cast(np.ndarray, screen.pose)  # a full fix has a pose
            st.time_without_fix_s = 0.0
            self._update_estimator(m, screen, ctx.faults, fixed)
        elif st.time_without_fix_s < cfg.dead_reckoning_limit_s and (
            screen.pose is not None or predicted is not None
        ):
            pose = screen.pose if screen.pose is not None else cast(np.ndarray, predicted)
            st.time_without_fix_s += self._period
        else:
            st.pose = screen.pose if screen.pose is not None else predicted
            if st.pose is not None:
                st.time_without_fix_s += self._period
            return None
        st.pose = pose
        return pose

    def _update_estimator(
        self, m: Measurement, screen: ScreenResult, faults: list[str], rtk_fixed: bool
    ) -> None:
        if self._estimator is None:
            return
        sample = estimator_sample(m, screen, self.config.estimator_fix_only, rtk_fixed)
        if sample is not None and self.config.delay_source is DelaySource.MEASURED:
            sample = at_fix_epoch(sample, self._state.speeds, fix_age_s(m))
        if sample is None:
            return
        estimate, fault = guarded_update(
            self._estimator, sample, self.slip_map, self.config, self._guard_ratio
        )
        if fault is not None:
            faults.append(fault)
        if estimate is not None:
            self._state.estimate = estimate

    def _shifted_plan(self) -> np.ndarray | None:
        """The last good plan advanced to the current step (held at its end), or None."""
        return self._state.plan.shifted(self._state.step_index)

    def _law_pose(self, pose: np.ndarray, ctx: StepContext) -> np.ndarray:
        """``pose`` advanced to when this step's command acts: over the fix's measured age
        (:func:`trackmpc.control.supervisor.delay.advance_fix`) or the assumed delay."""
        st, cfg = self._state, self.config

        def motion(p: np.ndarray, u: np.ndarray, dt: float) -> np.ndarray:
            return self._dead_reckon(p, u, ctx.slip_k, st.attitude, dt, ctx.speed_scale)

        if cfg.delay_source is not DelaySource.MEASURED:
            comp = cfg.delay_compensation_s
            return motion(pose, st.last_u, comp) if comp > 0.0 else pose
        if st.pose_t_s is None:
            return pose
        age = st.fix_age_s if st.fix_age_s is not None else cfg.assumed_fix_age_s
        return advance_fix(
            pose, st.history, st.pose_t_s, age, cfg.delay_compensation_s, st.last_u, motion
        )

    def _track(
        self,
        pose: np.ndarray,
        ctx: StepContext,
        dead_reckoning: bool,
        lost: bool = False,
        rtk_fixed: bool = False,
        reference_ended: bool = False,
    ) -> Command:
        st, cfg = self._state, self.config
        situation = Situation(
            pose=self._law_pose(pose, ctx),
            attitude=st.attitude,
            tau_s=ctx.tau_s + cfg.reference_advance_s,
            last_u=st.last_u,
            slip_k=ctx.slip_k,
            speed_scale=ctx.speed_scale,
            dead_reckoning=dead_reckoning,
            deadline_at_s=ctx.deadline_at_s,
            shifted_plan=self._shifted_plan(),
            cross_track_m=self._tracking.last_cross_track_m,
            rtk_fixed=rtk_fixed,
            encoder_mps=ctx.encoder_mps,
        )
        out = self._law.compute(situation)
        faults = ctx.faults
        faults.extend(out.faults)
        missed = self._clock() - ctx.start_s > self._deadline
        if out.u is not None and not missed:
            status = Status.DEAD_RECKONING if dead_reckoning else Status.OK
            good = out.plan if out.plan is not None else np.asarray(out.u, dtype=float)[None, :]
            st.plan.store(good, st.step_index)
            plan: np.ndarray | None = good
            st.fallback_s = 0.0
            u = np.asarray(out.u, dtype=float)
            if st.stop_reason is not None and not dead_reckoning:
                st.stop_reason = None  # the fault cleared: resume tracking
                faults.append("recovered")
        else:
            if missed:
                faults.append("deadline_overrun")
            st.fallback_s += self._period
            if st.fallback_s > cfg.fallback_limit_s + 1e-9:
                faults.append("fallback_limit")
                return self._stop(ctx, "fallback_limit", out)
            shifted = self._shifted_plan()
            u, status = fallback_input(shifted, out.fallback, missed, st.last_u, self._limits)
            plan = shifted if status is not Status.SOLVER_FAILED_FEEDFORWARD else None
        if reference_ended and status is Status.OK:
            status = Status.END_OF_PATH
        if lost:
            status = Status.TRACKING_LOST if status is Status.OK else status
            if cfg.tracking_loss_reaction is TrackingLossReaction.SLOW_DOWN:
                u = slow_down(u, cfg.tracking_loss_speed_mps)
        return self._command(u, status, ctx, out, missed=missed, plan=plan)

    def _stop(self, ctx: StepContext, reason: str | None, out: LawOutput | None = None) -> Command:
        """One step of a controlled stop (decelerate within the increment limit, then hold 0)."""
        st = self._state
        st.stop_reason = reason
        st.plan.clear()
        u = stop_command(st.last_u, self._limits)
        status = Status.STOPPED if np.all(u == 0.0) else Status.STOPPING
        return self._command(u, status, ctx, out)

    def _finish(self, ctx: StepContext) -> Command:
        """End of path: come to rest within the increment limit and stay there."""
        st = self._state
        st.plan.clear()
        u = stop_command(st.last_u, self._limits)
        return self._command(u, Status.END_OF_PATH, ctx)

    def _emergency(self, start: float, fault: str) -> Command:
        """The step failed internally: one step of a controlled stop, nothing else trusted."""
        st = self._state
        last = st.last_u if np.all(np.isfinite(st.last_u)) else np.zeros(2)
        u = stop_command(last, self._limits)
        st.plan.clear()
        st.stop_reason = "internal_error"
        status = Status.STOPPED if np.all(u == 0.0) else Status.STOPPING
        return Command(
            v_sl_mps=float(u[0]),
            v_sr_mps=float(u[1]),
            status=status,
            faults=(fault,),
            step_time_ms=1e3 * (self._clock() - start),
            reference_time_s=self.reference_time_s,
        )

    def _command(
        self,
        u: np.ndarray,
        status: Status,
        ctx: StepContext,
        out: LawOutput | None = None,
        *,
        missed: bool = False,
        plan: np.ndarray | None = None,
    ) -> Command:
        """:func:`shaped_command` with this supervisor's limits, speed limit and slip map (no
        plan: an empty one, shape (0, 2))."""
        return shaped_command(
            u,
            status,
            ctx,
            out,
            missed=missed,
            plan=plan if plan is not None else np.zeros((0, 2)),
            last_u=self._state.last_u,
            limits=self._limits,
            speed_limit_mps=self._speed_limit,
            slip_map=self.slip_map,
            slip_k_std=self.slip_k_std,
            clock=self._clock,
        )
