"""The trajectory-tracking controller: Measurement in, Command out, every control period.

One :class:`TrackingController` step (Fig. 3 of the paper):

1. screen the measurement (:mod:`trackmpc.control.safety`); a missing or rejected pose is
   replaced by dead reckoning with the slip-corrected model, for at most
   ``dead_reckoning_limit_s``, then the vehicle is brought to a controlled stop;
2. feed the GNSS/IMU/encoder sample to the Levenberg-Marquardt slip estimator (Sec. 2.2) and
   take its k1..k6;
3. look up the reference over the horizon (poses, curvature, speed, terrain attitude) and form
   the input reference u_ref: zero (the conventional NMPC), straight, the curvature feed-forward
   of Eqs. 7-10, or its slip-aware form;
4. solve the OCP of Eq. 11 (:mod:`trackmpc.control.ocp`) within the deadline; on failure or
   overrun use the shifted previous plan, else the feed-forward, else stop;
5. shape the command into the amplitude and increment limits and report everything.

The reference is tracked in time: step k tracks the reference at
``reference.start_time_s + k * Ts`` (the controller runs at a fixed rate, as on the vehicle).

Variants.  ``conventional``: planar model (Eq. 3), ideal ICR, u_ref = 0, no estimator, warm
start from the shifted previous solution.  ``improved``: terrain-aware model (Eq. 4) with the
measured roll/pitch, the LM slip estimate, the curvature feed-forward as u_ref and as the
initial guess.  Every feature can be switched on its own for ablations.
"""

from __future__ import annotations

import logging
import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from enum import Enum
from typing import Any

import numpy as np

from trackmpc.control.ocp import OcpConfig, OcpParameters, OcpSolution, TrackingOcp
from trackmpc.control.safety import (MeasurementScreen, ScreenConfig, dead_reckon, rate_limit,
                                     stop_command)
from trackmpc.feedforward import feedforward_speeds
from trackmpc.interfaces import Command, Measurement, Status
from trackmpc.kinematics import body_velocity
from trackmpc.reference import Reference
from trackmpc.slip import LMConfig, LMSlipEstimator, SlipEstimate, SlipMap, SlipSample
from trackmpc.vehicle import VehicleParams

__all__ = [
    "AttitudeSource",
    "ControllerConfig",
    "InitialGuess",
    "InputReference",
    "PRESETS",
    "PredictionModel",
    "TrackingController",
]

_LOG = logging.getLogger(__name__)


class PredictionModel(str, Enum):
    """Kinematic model inside the NMPC."""

    PLANAR = "planar"  # Eq. 3
    TERRAIN = "terrain"  # Eq. 4


class AttitudeSource(str, Enum):
    """Roll/pitch over the horizon for the terrain-aware model."""

    MEASURED = "measured"  # the IMU's current values, held over the horizon
    PREVIEW = "preview"  # the reference's terrain preview at each horizon step


class InputReference(str, Enum):
    """u_ref of the R-weighted term of Eq. 11."""

    ZERO = "zero"  # the paper's conventional NMPC ("input amplitude weight")
    STRAIGHT = "straight"  # v_d on both tracks
    CURVATURE = "curvature"  # the paper's feed-forward, Eqs. 7-10
    CURVATURE_SLIP_AWARE = "curvature_slip_aware"  # feed-forward through the estimated ICR


class InitialGuess(str, Enum):
    """Initial guess of the OCP solver."""

    SHIFTED = "shifted"  # the previous solution shifted by one step
    FEEDFORWARD = "feedforward"  # the curvature feed-forward (the paper's improved NMPC)


@dataclass(frozen=True, kw_only=True)
class ControllerConfig:
    """Everything that defines a controller variant.

    Parameters
    ----------
    name : str
        Label used in logs and result tables.
    model : PredictionModel
    attitude : AttitudeSource
        Only used with the terrain model.
    slip_estimation : bool
        Run the LM estimator and use its k1..k6 in the model (else the ideal ICR).
    input_reference : InputReference
    initial_guess : InitialGuess
    ocp : OcpConfig
        The optimal-control problem (Table 2 defaults).
    estimator : LMConfig
        The slip estimator.  The default adds a random-walk prior (``prior_weight = 0.1``) to the
        paper's pure least squares, which over-fits RTK noise on 2 s windows (see slip.py).
    screen : ScreenConfig
        Measurement screening thresholds.
    sideslip_compensation : bool
        Beyond the paper: subtract the crab angle ``atan2(v_y, v_x)`` that the estimated ICR
        geometry (x_c != 0) gives at the feed-forward inputs from the reference heading.  The
        paper's cost asks the body heading to equal the path tangent, which a vehicle that
        side-slips cannot do while staying on the path; Q then trades a lateral offset against
        the heading error.
    deadline_s : float or None
        Time budget of one step (s); None = the control period (100 ms).
    dead_reckoning_limit_s : float
        How long to keep tracking on dead reckoning without a usable pose before stopping (s).
    """

    name: str = "improved"
    model: PredictionModel = PredictionModel.TERRAIN
    attitude: AttitudeSource = AttitudeSource.MEASURED
    slip_estimation: bool = True
    input_reference: InputReference = InputReference.CURVATURE
    initial_guess: InitialGuess = InitialGuess.FEEDFORWARD
    ocp: OcpConfig = field(default_factory=OcpConfig)
    estimator: LMConfig = field(default_factory=lambda: LMConfig(prior_weight=0.1))
    screen: ScreenConfig = field(default_factory=ScreenConfig)
    sideslip_compensation: bool = False
    deadline_s: float | None = None
    dead_reckoning_limit_s: float = 1.0

    def __post_init__(self) -> None:
        for name, enum in (("model", PredictionModel), ("attitude", AttitudeSource),
                           ("input_reference", InputReference), ("initial_guess", InitialGuess)):
            value = getattr(self, name)
            try:
                object.__setattr__(self, name, enum(value))
            except ValueError:
                allowed = ", ".join(e.value for e in enum)
                raise ValueError(f"ControllerConfig.{name} = {value!r} is not allowed: choose one "
                                 f"of {allowed}") from None
        for name in ("slip_estimation", "sideslip_compensation"):
            if not isinstance(getattr(self, name), bool):
                raise ValueError(f"ControllerConfig.{name} = {getattr(self, name)!r} is not "
                                 "allowed: it must be true or false")
        for name, typ in (("ocp", OcpConfig), ("estimator", LMConfig), ("screen", ScreenConfig)):
            if not isinstance(getattr(self, name), typ):
                raise ValueError(f"ControllerConfig.{name} is not allowed: it must be a "
                                 f"{typ.__name__}")
        if self.deadline_s is not None and not (math.isfinite(self.deadline_s)
                                                and self.deadline_s > 0):
            raise ValueError(f"ControllerConfig.deadline_s = {self.deadline_s!r} is not allowed: "
                             "it must be a number > 0 (or null for the control period)")
        if not (math.isfinite(self.dead_reckoning_limit_s) and self.dead_reckoning_limit_s >= 0):
            raise ValueError(f"ControllerConfig.dead_reckoning_limit_s = "
                             f"{self.dead_reckoning_limit_s!r} is not allowed: it must be >= 0")

    @classmethod
    def conventional(cls, **overrides: Any) -> "ControllerConfig":
        """The paper's conventional NMPC: planar, ideal ICR, u_ref = 0, shifted warm start."""
        base = dict(name="conventional", model=PredictionModel.PLANAR, slip_estimation=False,
                    input_reference=InputReference.ZERO, initial_guess=InitialGuess.SHIFTED)
        return cls(**{**base, **overrides})

    @classmethod
    def improved(cls, **overrides: Any) -> "ControllerConfig":
        """The paper's improved NMPC: terrain model, LM slip estimate, curvature feed-forward."""
        return cls(**{"name": "improved", **overrides})

    @classmethod
    def preset(cls, name: str, **overrides: Any) -> "ControllerConfig":
        """A named preset (see :data:`PRESETS`) with field overrides."""
        try:
            base = PRESETS[name]
        except KeyError:
            raise ValueError(f"controller variant {name!r} is not known: choose one of "
                             f"{', '.join(sorted(PRESETS))}") from None
        return replace(base, **overrides) if overrides else base

    @property
    def period_s(self) -> float:
        return self.ocp.period_s


def _presets() -> dict[str, ControllerConfig]:
    conv = ControllerConfig.conventional()
    imp = ControllerConfig.improved()
    return {
        "conventional": conv,
        "improved": imp,
        # the paper's improved NMPC with the paper-exact estimator (no random-walk prior)
        "improved-paper-lm": replace(imp, name="improved-paper-lm", estimator=LMConfig()),
        # beyond the paper: slip-aware feed-forward and terrain preview
        "improved-plus": replace(imp, name="improved-plus",
                                 input_reference=InputReference.CURVATURE_SLIP_AWARE,
                                 attitude=AttitudeSource.PREVIEW, sideslip_compensation=True),
        "feedforward-only": replace(conv, name="feedforward-only",
                                    input_reference=InputReference.CURVATURE,
                                    initial_guess=InitialGuess.FEEDFORWARD),
    }


#: Named controller variants.
PRESETS: dict[str, ControllerConfig] = _presets()


@dataclass
class _State:
    """Mutable state of the controller between steps."""

    step_index: int = 0
    last_u: np.ndarray = field(default_factory=lambda: np.zeros(2))
    plan: np.ndarray | None = None  # (Np, 2) inputs of the last good plan
    plan_step: int = -1  # step index at which the plan was made
    pose: np.ndarray | None = None  # last pose estimate (measured or dead-reckoned)
    attitude: np.ndarray = field(default_factory=lambda: np.zeros(2))
    time_without_fix_s: float = 0.0
    stopping: bool = False
    estimate: SlipEstimate | None = None


class TrackingController:
    """NMPC trajectory-tracking controller of a tracked vehicle (the vehicle-facing API).

    Parameters
    ----------
    vehicle : VehicleParams
    config : ControllerConfig, optional
        Defaults to the ``improved`` preset.
    reference : Reference
        The trajectory to track.
    solve_observer : callable, optional
        Called after every OCP solve with (parameters, initial guess, solution); for benchmarks
        and solver studies (for example re-solving the same problems with IPOPT).

    Examples
    --------
    >>> controller = TrackingController(VehicleParams(), ControllerConfig.improved(), reference)
    >>> command = controller.step(measurement)        # every 100 ms
    >>> drive.set_speeds(command.v_sl_mps, command.v_sr_mps)
    """

    def __init__(self, vehicle: VehicleParams, config: ControllerConfig | None = None,
                 reference: Reference | None = None,
                 solve_observer: Callable[[OcpParameters, np.ndarray, OcpSolution], None]
                 | None = None) -> None:
        if not isinstance(vehicle, VehicleParams):
            raise ValueError(f"vehicle = {vehicle!r} is not allowed: it must be a VehicleParams")
        if not isinstance(reference, Reference):
            raise ValueError(f"reference = {reference!r} is not allowed: a Reference is needed")
        self.vehicle = vehicle
        self.config = config if config is not None else ControllerConfig.improved()
        if not isinstance(self.config, ControllerConfig):
            raise ValueError(f"config = {config!r} is not allowed: it must be a ControllerConfig")
        if abs(self.config.period_s - vehicle.control_period_s) > 1e-12:
            raise ValueError(f"ControllerConfig.ocp.period_s = {self.config.period_s} is not "
                             f"allowed: it must equal the vehicle's control period "
                             f"{vehicle.control_period_s} s")
        self.reference = reference
        self.slip_map = SlipMap(track_gauge_m=vehicle.track_gauge_m,
                                contact_length_m=vehicle.contact_length_m)
        self._ocp = TrackingOcp(self.config.ocp, self.slip_map)
        self._estimator = (LMSlipEstimator(self.slip_map, self.config.estimator)
                           if self.config.slip_estimation else None)
        self._screen = MeasurementScreen(self.config.screen, self.config.period_s)
        self._limits = self.config.ocp.limits
        self._deadline = (self.config.deadline_s if self.config.deadline_s is not None
                          else self.config.period_s)
        self._state = _State()
        self._observer = solve_observer

    # -- public ---------------------------------------------------------------------------
    def reset(self, last_command: np.ndarray | None = None) -> None:
        """Restart at the beginning of the reference (estimator and history cleared)."""
        self._state = _State()
        if last_command is not None:
            self._state.last_u = np.asarray(last_command, dtype=float).copy()
        self._screen.reset()
        if self._estimator is not None:
            self._estimator.reset()

    @property
    def slip_k(self) -> np.ndarray:
        """The slip parameters k1..k6 in use (zeros without estimation)."""
        return self._estimator.k.copy() if self._estimator is not None else np.zeros(6)

    @property
    def reference_time_s(self) -> float:
        """Reference time the next step will track (s)."""
        return self.reference.start_time_s + self._state.step_index * self.config.period_s

    def step(self, measurement: Measurement) -> Command:
        """One control step.  Never raises for sensor data; always returns a safe command."""
        start = time.perf_counter()
        try:
            command = self._step(measurement, start)
        except Exception as exc:  # noqa: BLE001 - the vehicle must get a command regardless
            _LOG.exception("controller step failed; commanding a controlled stop")
            command = self._emergency(start, f"internal_error:{type(exc).__name__}")
        self._state.last_u = command.u
        self._state.step_index += 1
        return command

    # -- the step ---------------------------------------------------------------------------
    def _step(self, m: Measurement, start: float) -> Command:
        st, cfg = self._state, self.config
        tau = self.reference_time_s
        predicted = None
        if st.pose is not None:
            predicted = dead_reckon(st.pose, st.last_u, self.slip_map, self.slip_k, st.attitude,
                                    cfg.period_s)
        screen = self._screen.screen(m if isinstance(m, Measurement) else _EMPTY, predicted)
        faults = list(screen.faults)
        if screen.attitude is not None:
            st.attitude = screen.attitude
        if screen.pose is not None:
            pose = screen.pose
            st.time_without_fix_s = 0.0
            self._update_estimator(m, screen, faults)
            if st.stopping:
                st.stopping = False  # the fault cleared: resume tracking
                faults.append("recovered")
        elif predicted is not None and st.time_without_fix_s < cfg.dead_reckoning_limit_s:
            pose = predicted
            st.time_without_fix_s += cfg.period_s
        else:
            st.pose = predicted
            if predicted is not None:
                st.time_without_fix_s += cfg.period_s
            return self._stop(start, faults + ["no_usable_pose"])
        st.pose = pose
        dead_reckoning = screen.pose is None
        return self._track(pose, tau, start, faults, dead_reckoning)

    def _update_estimator(self, m: Measurement, screen: Any, faults: list[str]) -> None:
        if self._estimator is None:
            return
        if screen.track_speeds is None or screen.attitude is None:
            return  # the window is restarted by the time gap this leaves
        sample = SlipSample(float(m.t_s), screen.pose, screen.track_speeds,
                            float(screen.attitude[0]), float(screen.attitude[1]))
        if not self._estimator.add_sample(sample):
            return
        k_before = self._estimator.k.copy()
        try:
            estimate = self._estimator.update()
        except Exception as exc:  # noqa: BLE001 - a diverging estimator must not stop control
            _LOG.warning("slip estimator failed (%s); keeping the last estimate", exc)
            self._estimator.reset(k_before)
            faults.append("estimator_failed")
            return
        if not np.all(np.isfinite(estimate.k)):
            self._estimator.reset(k_before)
            faults.append("estimator_nonfinite")
            return
        self._state.estimate = estimate

    def _horizon_inputs(self, tau: float, k: np.ndarray) -> tuple[np.ndarray, Any]:
        """Reference horizon samples (i = 0..Np) and u_ref for i = 0..Nc-1."""
        cfg = self.config
        ocp = cfg.ocp
        ref = self.reference.horizon(tau, ocp.horizon_steps, cfg.period_s)
        nc = ocp.control_steps
        speed, kappa = ref.speed_mps[:nc], ref.curvature_per_m[:nc]
        mode = cfg.input_reference
        vmax = ocp.limits.max_speed_mps
        if mode is InputReference.ZERO:
            u_ref = np.zeros((nc, 2))
        elif mode is InputReference.STRAIGHT:
            u_ref = np.clip(np.stack([speed, speed], axis=1), -vmax, vmax)
        else:
            u_ref = feedforward_speeds(speed, kappa, self.vehicle.track_gauge_m, vmax)
            if mode is InputReference.CURVATURE_SLIP_AWARE:
                icr = self.slip_map.icr(k, u_ref[:, 0], u_ref[:, 1])
                u_ref = feedforward_speeds(speed, kappa, self.vehicle.track_gauge_m, vmax, icr)
        return u_ref, ref

    def _crab_angle(self, ref: Any, k: np.ndarray) -> np.ndarray:
        """Side-slip angle atan2(v_y, v_x) of the estimated geometry along the horizon (Np,)."""
        speed, kappa = ref.speed_mps[1:], ref.curvature_per_m[1:]
        u = feedforward_speeds(speed, kappa, self.vehicle.track_gauge_m,
                               self.config.ocp.limits.max_speed_mps)
        icr = self.slip_map.icr(k, u[:, 0], u[:, 1])
        v_x, v_y, _ = body_velocity(u[:, 0], u[:, 1], icr)
        return np.where(np.abs(v_x) > 1e-3, np.arctan2(v_y, np.abs(v_x)), 0.0)

    def _attitude_horizon(self, ref: Any) -> np.ndarray:
        cfg = self.config
        n = cfg.ocp.horizon_steps
        if cfg.model is PredictionModel.PLANAR:
            return np.zeros((n, 2))
        if cfg.attitude is AttitudeSource.PREVIEW:
            return np.stack([ref.pitch_rad[:n], ref.roll_rad[:n]], axis=1)
        return np.tile(self._state.attitude, (n, 1))

    def _initial_guess(self, u_ref: np.ndarray, u_ff: np.ndarray) -> np.ndarray:
        st, nc = self._state, self.config.ocp.control_steps
        if self.config.initial_guess is InitialGuess.FEEDFORWARD:
            return u_ff
        shifted = self._shifted_plan()
        if shifted is not None:
            return shifted[:nc]
        return np.tile(st.last_u, (nc, 1))

    def _shifted_plan(self) -> np.ndarray | None:
        """The last good plan advanced to the current step (held at its end), or None."""
        st = self._state
        if st.plan is None:
            return None
        age = st.step_index - st.plan_step
        n = st.plan.shape[0]
        if age >= n:
            return None
        idx = np.minimum(np.arange(age, age + n), n - 1)
        return st.plan[idx]

    def _track(self, pose: np.ndarray, tau: float, start: float, faults: list[str],
               dead_reckoning: bool) -> Command:
        st, cfg = self._state, self.config
        k = self.slip_k
        u_ref, ref = self._horizon_inputs(tau, k)
        u_ff = u_ref if cfg.input_reference is not InputReference.ZERO else \
            feedforward_speeds(ref.speed_mps[:cfg.ocp.control_steps],
                               ref.curvature_per_m[:cfg.ocp.control_steps],
                               self.vehicle.track_gauge_m, cfg.ocp.limits.max_speed_mps)
        heading = ref.theta_rad[1:]
        if cfg.sideslip_compensation:
            heading = heading - self._crab_angle(ref, k)
        params = OcpParameters(
            pose=pose, last_input=st.last_u,
            reference_poses=np.stack([ref.x_m[1:], ref.y_m[1:], heading], axis=1),
            input_reference=u_ref, attitude=self._attitude_horizon(ref), slip_k=k)
        budget = self._deadline - (time.perf_counter() - start)
        solution = self._solve(params, self._initial_guess(u_ref, u_ff), budget, faults)
        elapsed = time.perf_counter() - start
        missed = elapsed > self._deadline
        # A Gauss-Newton iterate that stopped on the iteration cap is feasible and better than
        # its start: use it (real-time iteration practice); only failures fall back.
        usable = solution is not None and (solution.success or solution.status == "max_iterations")
        if usable and not missed:
            status = Status.DEAD_RECKONING if dead_reckoning else Status.OK
            plan = solution.horizon_inputs(cfg.ocp.horizon_steps)
            st.plan, st.plan_step = plan, st.step_index
            u = plan[0]
        else:
            u, status = self._fallback(u_ff, missed, faults)
            plan = self._shifted_plan() if status is not Status.SOLVER_FAILED_FEEDFORWARD else None
        if tau >= self.reference.end_time_s and status is Status.OK:
            status = Status.END_OF_PATH
        return self._command(u, status, faults, start, solution, missed, tau,
                             plan if plan is not None else np.zeros((0, 2)))

    def _solve(self, params: OcpParameters, guess: np.ndarray, budget_s: float,
               faults: list[str]) -> OcpSolution | None:
        try:
            solution = self._ocp.solve(params, guess, deadline_s=max(budget_s, 0.0))
        except Exception as exc:  # noqa: BLE001 - a solver error is a fault, not a crash
            _LOG.warning("OCP solver raised %s", exc)
            faults.append("solver_exception")
            return None
        if self._observer is not None:
            self._observer(params, guess, solution)
        if not np.all(np.isfinite(solution.z)):
            faults.append("solver_nonfinite")
            return None
        if solution.status == "max_iterations":
            faults.append("solver_not_converged")
        elif not solution.success:
            faults.append(f"solver_{solution.status.replace(' ', '_')}")
        return solution

    def _fallback(self, u_ff: np.ndarray, missed: bool, faults: list[str]
                  ) -> tuple[np.ndarray, Status]:
        shifted = self._shifted_plan()
        if missed:
            faults.append("deadline_overrun")
        if shifted is not None:
            return shifted[0], (Status.SOLVER_SLOW_PLAN if missed else Status.SOLVER_FAILED_PLAN)
        if np.all(np.isfinite(u_ff)):
            return u_ff[0], Status.SOLVER_FAILED_FEEDFORWARD
        return stop_command(self._state.last_u, self._limits), Status.STOPPING

    def _stop(self, start: float, faults: list[str]) -> Command:
        st = self._state
        st.stopping = True
        st.plan = None
        u = stop_command(st.last_u, self._limits)
        status = Status.STOPPED if np.all(u == 0.0) else Status.STOPPING
        return self._command(u, status, faults, start, None, False, self.reference_time_s,
                             np.zeros((0, 2)))

    def _emergency(self, start: float, fault: str) -> Command:
        last = self._state.last_u
        last = last if np.all(np.isfinite(last)) else np.zeros(2)
        u = stop_command(last, self._limits)
        return Command(v_sl_mps=float(u[0]), v_sr_mps=float(u[1]), status=Status.STOPPING,
                       faults=(fault,), step_time_ms=1e3 * (time.perf_counter() - start))

    def _command(self, u: np.ndarray, status: Status, faults: list[str], start: float,
                 solution: OcpSolution | None, missed: bool, tau: float, plan: np.ndarray
                 ) -> Command:
        u = rate_limit(np.asarray(u, dtype=float), self._state.last_u, self._limits)
        k = self.slip_k
        icr = self.slip_map.icr(k, float(u[0]), float(u[1])).as_array()
        return Command(
            v_sl_mps=float(u[0]), v_sr_mps=float(u[1]), status=status, faults=tuple(faults),
            solve_time_ms=1e3 * solution.solve_time_s if solution is not None else 0.0,
            step_time_ms=1e3 * (time.perf_counter() - start),
            iterations=solution.iterations if solution is not None else 0,
            slack=solution.slack if solution is not None else 0.0,
            predicted_poses=(solution.predicted_poses if solution is not None
                             else np.zeros((0, 3))),
            planned_inputs=plan, slip_k=k, icr=icr, reference_time_s=tau,
            deadline_missed=missed)


_EMPTY = Measurement(t_s=math.nan, x_m=math.nan, y_m=math.nan, theta_rad=math.nan,
                     pitch_rad=math.nan, roll_rad=math.nan)
