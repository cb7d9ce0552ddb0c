"""The NMPC tracking law (one step of the paper's Fig. 3) and the options that select a variant.

One step of :class:`NmpcLaw`, given the supervisor's pose estimate and k1..k6:

1. look up the reference over the horizon (poses, curvature, speed, terrain attitude) and form
   the input reference u_ref: zero (the conventional NMPC), straight, the curvature feed-forward
   of Eqs. 7-10 (:func:`trackmpc.model.feedforward.feedforward_speeds`), or its slip-aware form, the
   same feed-forward through the estimated ICR geometry of Eq. 5;
2. optionally shift the reference laterally by the offset integral
   (:mod:`trackmpc.control.nmpc.offset`) and turn its heading by the crab angle atan2(v_y, v_x) of
   the estimated geometry (side-slip compensation);
3. choose diag(Q) of the step: the RTK-fixed weights while the fix is RTK fixed and, with
   ``lag_weight_far``, the lag weight ramped up with the pose's distance along the reference
   heading from its reference point ``e_along = cos(theta_r) (x - x_r) + sin(theta_r) (y - y_r)``;
4. solve the OCP of Eq. 11 (:mod:`trackmpc.control.nmpc.ocp`) within the step's deadline; a solution
   that converged, or stopped on the iteration cap (feasible and better than its start: the
   real-time iteration practice), is used; anything else is a failure for the supervisor, with
   the feed-forward as the fallback.

The law's configuration is :class:`~trackmpc.control.nmpc.presets.ControllerConfig` (its options
are the enums of :mod:`~trackmpc.control.nmpc.options`); the vehicle-facing controller (the law
inside the supervisor) is :class:`~trackmpc.control.nmpc.controller.TrackingController`.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Callable
from typing import Any

import numpy as np

from trackmpc.control.law import Clock, LawOutput, Situation
from trackmpc.control.nmpc.config import OcpConfig
from trackmpc.control.nmpc.drive_following import DriveFollowing
from trackmpc.control.nmpc.ocp import OcpParameters, OcpSolution, TrackingOcp
from trackmpc.control.nmpc.offset import LateralOffsetIntegrator, shift_laterally
from trackmpc.control.nmpc.options import (
    AttitudeSource,
    InitialGuess,
    InputReference,
    PredictionModel,
)
from trackmpc.control.nmpc.presets import ControllerConfig
from trackmpc.control.nmpc.slip_horizon import SlipHorizon
from trackmpc.model.feedforward import feedforward_speeds
from trackmpc.model.kinematics import ICR, body_velocity
from trackmpc.model.slip_map import SlipMap
from trackmpc.model.vehicle import VehicleParams
from trackmpc.reference import Reference, ReferenceSample

__all__ = [
    "NmpcLaw",
    "SolveObserver",
]

_LOG = logging.getLogger(__name__)

#: Called after every OCP solve with (parameters, initial guess, solution).
SolveObserver = Callable[[OcpParameters, np.ndarray, OcpSolution], None]


def _columns(*columns: np.ndarray) -> np.ndarray:
    """``np.stack(columns, axis=1)`` of equal-length 1-D arrays (a third of its cost; the law
    stacks twice per step)."""
    out = np.empty((columns[0].shape[0], len(columns)))
    for i, column in enumerate(columns):
        out[:, i] = column
    return out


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
        # the slip-aware horizon numerics compiled (bit for bit the NumPy path's, which
        # stays for other options and for inputs the compiled clips would treat differently)
        self._slip_horizon = (
            SlipHorizon(
                slip_map,
                vehicle.track_gauge_m,
                config.ocp.limits.max_speed_mps,
                config.ocp.horizon_steps,
                config.ocp.control_steps,
            )
            if config.input_reference is InputReference.CURVATURE_SLIP_AWARE
            else None
        )
        # a transient larger than the largest shift is not a bias (module offset)
        self.offset = LateralOffsetIntegrator(
            config.offset_integral_gain_per_s,
            config.offset_limit_m,
            2.0 * config.offset_limit_m,
            config.offset_frame,
        )
        self.drives = DriveFollowing(
            config.saturation_gap_mps, max(1, round(config.saturation_window_s / config.period_s))
        )

    def reset(self) -> None:
        """Forget the lateral offset and the drive-saturation window (the warm start is the
        supervisor's shifted plan)."""
        self.offset.reset()
        self.drives.reset()

    def set_reference(self, reference: Reference) -> None:
        """Track ``reference`` from the next step on; the lateral offset integral, an estimate
        of a persistent disturbance (a cross-slope), is kept."""
        self.reference = reference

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
            return _columns(ref.pitch_rad[:n], ref.roll_rad[:n])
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
        fast = (
            self._slip_horizon(ref.speed_mps, ref.curvature_per_m, k, cfg.sideslip_compensation)
            if self._slip_horizon is not None
            else None
        )
        icr: ICR | None = None
        if fast is not None:
            ff, u_ref, crab = fast
        else:
            ff = self.feedforward(ref)
            # the estimated geometry along the feed-forward, once for u_ref and the crab angle
            needs_icr = (
                cfg.sideslip_compensation
                or cfg.input_reference is InputReference.CURVATURE_SLIP_AWARE
            )
            icr = self.slip_map.icr(k, ff[:, 0], ff[:, 1]) if needs_icr else None
            u_ref = self.input_reference(ref, ff, k, icr)
            crab = None
        scale = float(situation.speed_scale)
        if scale != 1.0:  # the tracks move the ground s times their speed: command 1/s of it
            ff, u_ref = ff / scale, u_ref / scale
        # the initial guess / fallback: the input reference unless that is zero
        u_ff = ff[: cfg.ocp.control_steps] if cfg.input_reference is InputReference.ZERO else u_ref
        heading = ref.theta_rad[1:]
        saturated = self.drives.update(situation.last_u, situation.encoder_mps)
        shift = self.offset.update(
            situation.cross_track_m, situation.rtk_fixed, cfg.period_s, float(ref.theta_rad[0])
        )
        x_ref, y_ref = shift_laterally(ref.x_m[1:], ref.y_m[1:], heading, shift)
        if cfg.sideslip_compensation:
            if crab is None:
                tail = None if icr is None else ICR.trusted(icr.y_l[1:], icr.y_r[1:], icr.x_c[1:])
                crab = self.crab_angle(ff[1:], k, tail)
            heading = heading - crab
        params = OcpParameters(
            pose=situation.pose,
            last_input=situation.last_u,
            reference_poses=_columns(x_ref, y_ref, heading),
            input_reference=u_ref,
            attitude=self._attitude_horizon(ref, situation.attitude),
            slip_k=k,
            speed_scale=scale,
            q_weights=_scheduled_q(cfg.ocp, situation, ref, saturated),
        )
        budget = situation.deadline_at_s - self._clock()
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


def _scheduled_q(
    ocp: OcpConfig, situation: Situation, ref: ReferenceSample, saturated: bool = False
) -> tuple[float, float, float] | None:
    """diag(Q) of this step (None = the configuration's): the fix-quality schedule, then the lag
    weight ramped to ``lag_weight_far`` (``lag_weight_saturated`` while the drives are
    ``saturated``) with the distance along the path to the reference point
    (:class:`~trackmpc.control.nmpc.config.OcpConfig`)."""
    q = ocp.q_weights_rtk_fixed if situation.rtk_fixed else None
    far = ocp.lag_weight_far
    if far is None:
        return q
    if saturated and ocp.lag_weight_saturated is not None:
        far = ocp.lag_weight_saturated
    base = ocp.q_weights if q is None else q
    theta = float(ref.theta_rad[0])
    pose = situation.pose
    lag_m = abs(
        math.cos(theta) * (float(pose[0]) - float(ref.x_m[0]))
        + math.sin(theta) * (float(pose[1]) - float(ref.y_m[0]))
    )
    ramp = min(max(lag_m / ocp.lag_far_m - 1.0, 0.0), 1.0)
    if ramp == 0.0:
        return q
    return (base[0] + ramp * (far - base[0]), base[1], base[2])
