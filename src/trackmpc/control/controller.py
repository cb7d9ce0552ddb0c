"""The NMPC trajectory-tracking controller of the paper: Measurement in, Command out.

:class:`TrackingController` is the NMPC law below inside the safety supervisor of
:mod:`trackmpc.control.supervisor` (measurement screen, dead reckoning, slip estimator, reference
clock, fallbacks, command shaping: read its module docstring for the reliability rules and the
fault names).  One step of the law (Fig. 3 of the paper):

1. take the supervisor's pose estimate and k1..k6 (the LM slip estimate of Sec. 2.2, or zeros);
2. look up the reference over the horizon (poses, curvature, speed, terrain attitude) and form
   the input reference u_ref: zero (the conventional NMPC), straight, the curvature feed-forward
   of Eqs. 7-10, or its slip-aware form;
3. solve the OCP of Eq. 11 (:mod:`trackmpc.control.ocp`) within the step's deadline; a solution
   that converged, or stopped on the iteration cap (feasible and better than its start: the
   real-time iteration practice), is used; anything else is a failure for the supervisor, with
   the feed-forward as the fallback when no shifted plan is left.

Variants.  ``conventional``: planar model (Eq. 3), ideal ICR, u_ref = 0, no estimator, warm
start from the shifted previous solution.  ``improved``: terrain-aware model (Eq. 4) with the
measured roll/pitch, the LM slip estimate, the curvature feed-forward as u_ref and as the
initial guess.  Every feature can be switched on its own for ablations.
"""

from __future__ import annotations

import logging
from collections.abc import Callable
from dataclasses import dataclass, replace
from enum import Enum
from typing import Any, cast

import numpy as np

from trackmpc._validate import FLAG, NON_NEGATIVE, POSITIVE, Choice, InstanceOf, Text, param
from trackmpc.control.law import Clock, LawOutput, Situation
from trackmpc.control.ocp import OcpConfig, OcpParameters, OcpSolution, TrackingOcp
from trackmpc.control.offset import LateralOffsetIntegrator, shift_laterally
from trackmpc.control.supervisor import SupervisedController
from trackmpc.control.supervisor_config import SupervisorConfig
from trackmpc.errors import UnknownControllerError
from trackmpc.feedforward import feedforward_speeds
from trackmpc.kinematics import ICR, body_velocity
from trackmpc.reference import Reference
from trackmpc.slip import LMConfig, SlipEstimator, SlipMap
from trackmpc.slip_ekf import EkfConfig
from trackmpc.vehicle import VehicleParams

__all__ = [
    "AttitudeSource",
    "ControllerConfig",
    "InitialGuess",
    "InputReference",
    "NmpcLaw",
    "PRESETS",
    "PRESET_DESCRIPTIONS",
    "PredictionModel",
    "TrackingController",
    "adaptive_config",
]

_LOG = logging.getLogger(__name__)

#: Called after every OCP solve with (parameters, initial guess, solution).
SolveObserver = Callable[[OcpParameters, np.ndarray, OcpSolution], None]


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
class ControllerConfig(SupervisorConfig):
    """Everything that defines an NMPC variant (the supervisor's settings are inherited from
    :class:`~trackmpc.control.supervisor_config.SupervisorConfig`).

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
    sideslip_compensation : bool
        Beyond the paper: subtract the crab angle ``atan2(v_y, v_x)`` that the estimated ICR
        geometry (x_c != 0) gives at the feed-forward inputs from the reference heading.  The
        paper's cost asks the body heading to equal the path tangent, which a vehicle that
        side-slips cannot do while staying on the path; Q then trades a lateral offset against
        the heading error.
    offset_integral_gain_per_s : float
        Beyond the paper: offset-free tracking, the gain k_i (1/s) of the integral of the
        cross-track error that shifts the reference laterally (:mod:`trackmpc.control.offset`:
        cross-slopes, ruts, drive mismatch leave a steady offset otherwise); 0 = off.
    offset_limit_m : float
        Largest lateral shift of the reference by the integral (m).

    The estimator (``LMConfig`` or ``EkfConfig``), the measurement screen and the supervisor's
    limits and reactions are :class:`~trackmpc.control.supervisor_config.SupervisorConfig`'s.
    """

    name: str = param("improved", Text())
    model: PredictionModel = param(PredictionModel.TERRAIN, Choice(PredictionModel))
    attitude: AttitudeSource = param(AttitudeSource.MEASURED, Choice(AttitudeSource))
    slip_estimation: bool = param(True, FLAG)
    input_reference: InputReference = param(InputReference.CURVATURE, Choice(InputReference))
    initial_guess: InitialGuess = param(InitialGuess.FEEDFORWARD, Choice(InitialGuess))
    ocp: OcpConfig = param(constraint=InstanceOf(OcpConfig), factory=OcpConfig)
    sideslip_compensation: bool = param(False, FLAG)
    offset_integral_gain_per_s: float = param(0.0, NON_NEGATIVE)
    offset_limit_m: float = param(0.15, POSITIVE)

    @classmethod
    def conventional(cls, **overrides: Any) -> ControllerConfig:
        """The paper's conventional NMPC: planar, ideal ICR, u_ref = 0, shifted warm start."""
        base = dict(
            name="conventional",
            model=PredictionModel.PLANAR,
            slip_estimation=False,
            input_reference=InputReference.ZERO,
            initial_guess=InitialGuess.SHIFTED,
        )
        return cls(**{**base, **overrides})

    @classmethod
    def improved(cls, **overrides: Any) -> ControllerConfig:
        """The paper's improved NMPC: terrain model, LM slip estimate, curvature feed-forward."""
        return cls(**{"name": "improved", **overrides})

    @classmethod
    def preset(cls, name: str, **overrides: Any) -> ControllerConfig:
        """A named preset (see :data:`PRESETS`) with field overrides."""
        try:
            base = PRESETS[name]
        except KeyError:
            raise UnknownControllerError(
                f"controller variant {name!r} is not known: choose one "
                f"of {', '.join(sorted(PRESETS))}"
            ) from None
        return replace(base, **overrides) if overrides else base

    @property
    def period_s(self) -> float:
        """Control period Ts of the OCP (s)."""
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
        "improved-plus": replace(
            imp,
            name="improved-plus",
            input_reference=InputReference.CURVATURE_SLIP_AWARE,
            attitude=AttitudeSource.PREVIEW,
            sideslip_compensation=True,
        ),
        "feedforward-only": replace(
            conv,
            name="feedforward-only",
            input_reference=InputReference.CURVATURE,
            initial_guess=InitialGuess.FEEDFORWARD,
        ),
        "adaptive": adaptive_config(),
    }


def adaptive_config(**overrides: Any) -> ControllerConfig:
    """The project's recommended preset (``adaptive``): the improved NMPC plus everything
    that measurably helps on the tune set (docs/tuning.md, "The recommended preset"):

    * the EKF slip estimator (:mod:`trackmpc.slip_ekf`) instead of the 2 s LM window: it keeps
      the information of every past sample, does not over-fit RTK noise and reports the
      covariance of k (``Command.slip_k_std``); fed only with RTK-fixed samples;
    * slip-aware feed-forward (the input reference through the estimated ICR), the terrain
      preview of roll/pitch over the horizon and the side-slip-compensated reference heading;
    * GNSS lever-arm compensation with the measured heading, roll and pitch;
    * delay compensation: the pose is predicted over the receiver's and the drives' known
      delays before the OCP;
    * offset-free tracking: the integral of the RTK-fixed cross-track error shifts the
      reference laterally (:mod:`trackmpc.control.offset`);
    * a Gauss-Newton stopping tolerance matched to what the drives can execute.

    The weights and the estimator's noise levels are the tune-set study's
    (``trackmpc tune adaptive``; docs/tuning.md).
    """
    # The study's best trial (docs/tuning/adaptive/preset.yaml, trial 14 of adaptive@tune:
    # 24 trials on the tune set, 2 seeds per entry, objective lateral + heading normalised by
    # the conventional NMPC, search space docs/tuning/adaptive/space.yaml); the test
    # tests/control/test_adaptive.py checks the two agree.
    ocp = OcpConfig(
        horizon_steps=19,
        q_weights=(50.0, 50.0, 97.9402601285109),
        r_weights=(0.8468970398074924, 0.8468970398074924),
        s_weights=(8.375435362765046, 8.375435362765046),
        # Gauss-Newton stops once a step changes no track speed by more than
        # 0.1 mm/s, 15x below the drives' command quantum (1.45 mm/s,
        # docs/field-calibration.md): the paper's 1e-9 m/s buys nothing the drives
        # can execute and costs 3-4 extra iterations per step.
        step_tolerance=1e-4,
    )
    base = dict(
        name="adaptive",
        input_reference=InputReference.CURVATURE_SLIP_AWARE,
        attitude=AttitudeSource.PREVIEW,
        sideslip_compensation=True,
        lever_arm_compensation=True,
        estimator_fix_only=True,
        estimator=EkfConfig(
            k_random_walk_sigma=0.021676134307601933, pose_process_sigma=0.013134294394503945
        ),
        delay_compensation_s=0.06708017565385271,
        offset_integral_gain_per_s=0.06267750487330472,
        ocp=ocp,
    )
    return ControllerConfig(**{**base, **overrides})


#: Named controller variants.
PRESETS: dict[str, ControllerConfig] = _presets()

#: One line per preset, for ``trackmpc controllers`` and the README.
PRESET_DESCRIPTIONS: dict[str, str] = {
    "conventional": "the paper's conventional NMPC: planar model, ideal ICR, input weight "
    "towards zero",
    "improved": "the paper's improved NMPC: terrain model, LM slip estimate (with a prior), "
    "curvature feed-forward",
    "improved-paper-lm": "improved NMPC with the estimator exactly as in the paper (no prior)",
    "improved-plus": "improved + slip-aware feed-forward, terrain preview, side-slip-compensated "
    "heading",
    "feedforward-only": "conventional + the curvature feed-forward (no estimator, planar)",
    "adaptive": "recommended: improved-plus with the EKF slip estimator (RTK-fixed samples "
    "only), GNSS lever-arm and delay compensation, offset-free (integral) lateral "
    "tracking",
}


class NmpcLaw:
    """The NMPC tracking law: feed-forward, input reference and the OCP of Eq. 11 (module
    docstring).

    Parameters
    ----------
    vehicle : VehicleParams
    config : ControllerConfig
    reference : Reference
    slip_map : SlipMap
        Eq. 5 map of the prediction model (the supervisor's).
    ocp : TrackingOcp, optional
        The compiled problem (built from ``config.ocp`` when not given); inject one to study or
        fault the solver.
    clock : callable
        The supervisor's clock (for the deadline).
    solve_observer : callable, optional
        Called after every OCP solve with (parameters, initial guess, solution).
    """

    def __init__(
        self,
        vehicle: VehicleParams,
        config: ControllerConfig,
        reference: Reference,
        slip_map: SlipMap,
        ocp: TrackingOcp | None,
        clock: Clock,
        solve_observer: SolveObserver | None = None,
    ) -> None:
        self.vehicle = vehicle
        self.config = config
        self.reference = reference
        self.slip_map = slip_map
        self.ocp = ocp if ocp is not None else TrackingOcp(config.ocp, slip_map, clock)
        self._clock = clock
        self._observer = solve_observer
        # a transient larger than the largest shift is not a bias (module offset)
        self.offset = LateralOffsetIntegrator(
            config.offset_integral_gain_per_s, config.offset_limit_m, 2.0 * config.offset_limit_m
        )

    def reset(self) -> None:
        """Forget the lateral offset (the warm start is the supervisor's shifted plan)."""
        self.offset.reset()

    def feedforward(self, ref: Any) -> np.ndarray:
        """The paper's feed-forward (Eqs. 7-10) at every horizon sample, shape (Np + 1, 2).

        Computed once per step; the input reference, the initial guess and the crab angle all
        take their slices of it.
        """
        return feedforward_speeds(
            ref.speed_mps,
            ref.curvature_per_m,
            self.vehicle.track_gauge_m,
            self.config.ocp.limits.max_speed_mps,
        )

    def input_reference(
        self, ref: Any, ff: np.ndarray, k: np.ndarray, icr: ICR | None = None
    ) -> np.ndarray:
        """u_ref for i = 0..Nc-1 (the R-weighted term of Eq. 11), shape (Nc, 2).

        ``icr`` is the estimated geometry at ``ff`` (computed from ``k`` when not given)."""
        cfg = self.config
        nc = cfg.ocp.control_steps
        mode = cfg.input_reference
        if mode is InputReference.ZERO:
            return np.zeros((nc, 2))
        speed = ref.speed_mps[:nc]
        if mode is InputReference.STRAIGHT:
            vmax = cfg.ocp.limits.max_speed_mps
            return np.clip(np.stack([speed, speed], axis=1), -vmax, vmax)
        if mode is InputReference.CURVATURE_SLIP_AWARE:
            icr = icr if icr is not None else self.slip_map.icr(k, ff[:, 0], ff[:, 1])
            head = ICR.trusted(icr.y_l[:nc], icr.y_r[:nc], icr.x_c[:nc])
            return feedforward_speeds(
                speed,
                ref.curvature_per_m[:nc],
                self.vehicle.track_gauge_m,
                cfg.ocp.limits.max_speed_mps,
                head,
            )
        return ff[:nc]

    def crab_angle(self, ff: np.ndarray, k: np.ndarray, icr: ICR | None = None) -> np.ndarray:
        """Side-slip angle atan2(v_y, v_x) of the estimated geometry at the feed-forward inputs
        ``ff`` (shape (M, 2); ``icr``: that geometry, computed from ``k`` when not given); 0
        where the forward speed vanishes."""
        icr = icr if icr is not None else self.slip_map.icr(k, ff[:, 0], ff[:, 1])
        v_x, v_y, _ = body_velocity(ff[:, 0], ff[:, 1], icr)
        return np.where(np.abs(v_x) > 1e-3, np.arctan2(v_y, np.abs(v_x)), 0.0)

    def _attitude_horizon(self, ref: Any, attitude: np.ndarray) -> np.ndarray:
        cfg = self.config
        n = cfg.ocp.horizon_steps
        if cfg.model is PredictionModel.PLANAR:
            return np.zeros((n, 2))
        if cfg.attitude is AttitudeSource.PREVIEW:
            return np.stack([ref.pitch_rad[:n], ref.roll_rad[:n]], axis=1)
        return np.tile(attitude, (n, 1))

    def _initial_guess(
        self, u_ff: np.ndarray, shifted: np.ndarray | None, last_u: np.ndarray
    ) -> np.ndarray:
        nc = self.config.ocp.control_steps
        if self.config.initial_guess is InitialGuess.FEEDFORWARD:
            return u_ff
        if shifted is not None:
            return shifted[:nc]
        return np.tile(last_u, (nc, 1))

    def compute(self, situation: Situation) -> LawOutput:
        """One NMPC solve from the supervisor's pose estimate."""
        cfg = self.config
        k = situation.slip_k
        ref = self.reference.horizon(situation.tau_s, cfg.ocp.horizon_steps, cfg.period_s)
        ff = self.feedforward(ref)
        # the estimated geometry along the feed-forward, once for u_ref and the crab angle
        needs_icr = (
            cfg.sideslip_compensation or cfg.input_reference is InputReference.CURVATURE_SLIP_AWARE
        )
        icr = self.slip_map.icr(k, ff[:, 0], ff[:, 1]) if needs_icr else None
        u_ref = self.input_reference(ref, ff, k, icr)
        # the initial guess / fallback: the input reference unless that is zero
        u_ff = ff[: cfg.ocp.control_steps] if cfg.input_reference is InputReference.ZERO else u_ref
        heading = ref.theta_rad[1:]
        shift = self.offset.update(situation.cross_track_m, situation.rtk_fixed, cfg.period_s)
        x_ref, y_ref = shift_laterally(ref.x_m[1:], ref.y_m[1:], heading, shift)
        if cfg.sideslip_compensation:
            tail = None if icr is None else ICR.trusted(icr.y_l[1:], icr.y_r[1:], icr.x_c[1:])
            heading = heading - self.crab_angle(ff[1:], k, tail)
        params = OcpParameters(
            pose=situation.pose,
            last_input=situation.last_u,
            reference_poses=np.stack([x_ref, y_ref, heading], axis=1),
            input_reference=u_ref,
            attitude=self._attitude_horizon(ref, situation.attitude),
            slip_k=k,
        )
        budget = situation.deadline_s - self._clock()
        faults: list[str] = []
        guess = self._initial_guess(u_ff, situation.shifted_plan, situation.last_u)
        solution = self._solve(params, guess, budget, faults)
        out = LawOutput(u=None, fallback=u_ff[0], faults=faults)
        if solution is None:
            return out
        out.solve_time_ms = 1e3 * solution.solve_time_s
        out.iterations = solution.iterations
        out.slack = solution.slack
        out.predicted_poses = solution.predicted_poses
        # A Gauss-Newton iterate that stopped on the iteration cap is feasible and better than
        # its start: use it (real-time iteration practice); only failures fall back.
        if solution.success or solution.status == "max_iterations":
            out.plan = solution.horizon_inputs(cfg.ocp.horizon_steps)
            out.u = out.plan[0]
        return out

    def _solve(
        self, params: OcpParameters, guess: np.ndarray, budget_s: float, faults: list[str]
    ) -> OcpSolution | None:
        try:
            solution = self.ocp.solve(params, guess, deadline_s=max(budget_s, 0.0))
        except Exception as exc:  # a solver error is a fault, not a crash
            _LOG.warning("OCP solver raised %s", exc)
            faults.append("solver_exception")
            return None
        if self._observer is not None:
            try:
                self._observer(params, guess, solution)
            except Exception as exc:  # a diagnostics hook must not stop the vehicle
                _LOG.warning("solve observer raised %s", exc)
                faults.append("observer_failed")
        if not np.all(np.isfinite(solution.z)):
            faults.append("solver_nonfinite")
            return None
        if solution.status == "max_iterations":
            faults.append("solver_not_converged")
        elif not solution.success:
            faults.append(f"solver_{solution.status.replace(' ', '_')}")
        return solution


class TrackingController(SupervisedController):
    """NMPC trajectory-tracking controller of a tracked vehicle (the vehicle-facing API).

    Parameters
    ----------
    vehicle : VehicleParams
        What the controller knows of the vehicle (Table 1 unless measured otherwise).
    config : ControllerConfig, optional
        Defaults to the ``improved`` preset.
    reference : Reference
        The trajectory to track.
    solve_observer : callable, optional
        Called after every OCP solve with (parameters, initial guess, solution); for benchmarks
        and solver studies (for example re-solving the same problems with IPOPT).
    ocp : TrackingOcp, optional
        The compiled OCP to use (default: built from ``config.ocp``).
    estimator : SlipEstimator, optional
        The slip estimator to use (default: built from ``config.estimator``, the LM window or
        the EKF).
    clock : callable, optional
        Monotonic clock in seconds for the deadline and step times (default
        ``time.perf_counter``).

    Examples
    --------
    >>> controller = TrackingController(VehicleParams(), ControllerConfig.improved(), reference)
    >>> command = controller.step(measurement)        # every 100 ms
    >>> drive.set_speeds(command.v_sl_mps, command.v_sr_mps)
    """

    def __init__(
        self,
        vehicle: VehicleParams,
        config: ControllerConfig | None = None,
        reference: Reference | None = None,
        solve_observer: SolveObserver | None = None,
        *,
        ocp: TrackingOcp | None = None,
        estimator: SlipEstimator | None = None,
        clock: Clock | None = None,
    ) -> None:
        config = config if config is not None else ControllerConfig.improved()
        if not isinstance(config, ControllerConfig):
            from trackmpc.errors import InvalidParameterError

            raise InvalidParameterError(
                f"config = {config!r} is not allowed: it must be a ControllerConfig"
            )
        # the supervisor rejects a missing reference (InvalidParameterError)
        super().__init__(
            vehicle,
            config,
            cast(Reference, reference),
            None,
            config.ocp.limits,
            config.period_s,
            estimator=estimator,
            clock=clock,
        )
        self.config: ControllerConfig = config
        self.law = NmpcLaw(
            vehicle, config, self.reference, self.slip_map, ocp, self._clock, solve_observer
        )
        self._law = self.law

    @property
    def ocp(self) -> TrackingOcp:
        """The compiled OCP (for diagnostics and benchmarks)."""
        return self.law.ocp
