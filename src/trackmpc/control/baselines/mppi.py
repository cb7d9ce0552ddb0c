"""An MPPI sampling controller in the style of Nav2's MPPI controller, on the ICR model.

Model Predictive Path Integral control (Williams, Aldrich, Theodorou, J. Guidance, Control, and
Dynamics 40(2), 2017), structured like ``nav2_mppi_controller`` (ROS 2 Navigation).  One step,
vectorised over the K samples with NumPy:

1. nominal sequence ``U0`` (N x 2 track speeds, m/s): the supervisor's shifted previous plan
   (``Situation.shifted_plan``, held at its end), or else the curvature feed-forward of the
   reference over the horizon;
2. sampling in body commands: ``(v, omega)`` of ``U0`` through the ICR model, plus Gaussian
   noise ``sigma_v``, ``sigma_omega`` per step (sample 0 keeps the nominal);
3. every sample goes through the baselines' one shaping (turning-radius limit, ICR inversion,
   amplitude scaling; :mod:`trackmpc.control.supervisor.shaping`) and then, step by step, the
   increment limit from the command applied now (:func:`trackmpc.model.limits.enforce`), so each
   sampled sequence is inside both limits;
4. rollout of the ICR model (Eq. 4, ``trackmpc.model.kinematics``, measured attitude held, ideal
   or estimated geometry) by forward Euler (Eq. 13): the headings are a cumulative sum of yaw
   rates, so :func:`~trackmpc.model.kinematics.pose_rate_expr` is evaluated once on the (K, N)
   arrays and the positions are cumulative sums;
5. critics summed over the horizon against ``p_r(tau + (i+1) Ts)``, with ``e_lat``, ``e_lon``
   the pose error in the reference frame::

       path       w_path  e_lat^2
       progress   w_prog  e_lon^2
       heading    w_head  (theta - theta_r)^2    the start's 2 pi offset removed, not wrapped
       smoothness w_du    |u_i - u_{i-1}|^2      u_{-1} = the command applied now
       constraint w_c     |u_i - u~_i|_1         u~ = the raw inversion before the limits

6. softmax weights ``w_k = exp(-(c_k - min c) / lambda)``, plan ``U = sum w_k U_k``: a convex
   combination of sequences inside the limits needs no clipping.  ``iterations > 1`` repeats 2-6.

``seed`` seeds one ``numpy.random.Generator`` that :meth:`MppiLaw.reset` reseeds; the plan goes
to the supervisor as ``LawOutput.plan``, so a failed or late step falls back on its remainder.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass
from typing import Any

import numpy as np

from trackmpc._validate import NON_NEGATIVE, POSITIVE, Integer, Text, param
from trackmpc.control.baselines.common import (
    BaselineConfig,
    BaselineController,
    BaselineLaw,
    feedforward,
)
from trackmpc.control.law import LawOutput, Situation
from trackmpc.model.kinematics import ICR, body_velocity, pose_rate_expr, wrap_angle
from trackmpc.model.limits import enforce
from trackmpc.reference import ReferenceSample

__all__ = ["MppiConfig", "MppiController", "MppiLaw", "MppiResult"]

_LOG = logging.getLogger(__name__)


@dataclass(frozen=True, kw_only=True)
class MppiConfig(BaselineConfig):
    """MPPI sampling controller (Williams et al. 2017; Nav2's MPPI structure; module docstring).

    Default weights: the grid search of ``benchmarks/tune_baselines_grid.py`` on ``paper-sim``
    with the noise seeds 101-103 only (never the scenario's own seed, 1, on which comparisons
    are reported): score = mean over the seeds of ``lateral_cm.mean + longitudinal_cm.mean +
    100 heading_rad.mean``, a run with a constraint violation or without reaching the end of
    the path disqualifying; rounds extend a grid past an edge on which the best lay.
    Grid (43 combinations; the other fields at the values below): ``temperature in {0.3, 1,
    3}`` x ``yaw_rate_noise_radps in {0.05, 0.1, 0.2}`` x ``path_weight in {400, 1000}`` x
    ``constraint_weight in {0, 1}``; round 2 ``temperature in {1, 2}`` x
    ``yaw_rate_noise_radps in {0.025, 0.05}`` (path 1000, constraint 0); round 3
    ``path_weight = 2500`` (temperature 1 and 2); round 4 ``path_weight = 150``
    (``yaw_rate_noise_radps`` 0.1 and 0.2).  Chosen (score 2.87; lateral 0.49 cm,
    longitudinal 1.30 cm, heading 0.011 rad): ``temperature = 1``,
    ``yaw_rate_noise_radps = 0.1``, ``path_weight = 400``, ``constraint_weight = 0`` (the
    constraint critic stays available; on paper-sim the limits rarely cut a sample off).

    Parameters
    ----------
    samples : int
        K, sampled sequences per iteration (>= 1; 1000 as Nav2's ``batch_size``).
    horizon_steps : int
        N, steps of one control period each (20 x 0.1 s = 2 s).
    iterations : int
        Sampling rounds per control step (Nav2's ``iteration_count``).
    temperature : float
        lambda of the softmax weights (cost units).
    speed_noise_mps : float
        sigma_v of the forward-speed perturbation (m/s).
    yaw_rate_noise_radps : float
        sigma_omega of the yaw-rate perturbation (rad/s).
    path_weight : float
        w_path on the squared cross-track error (1/m^2).
    progress_weight : float
        w_prog on the squared along-track error (1/m^2).
    heading_weight : float
        w_head on the squared heading error (1/rad^2).
    smoothness_weight : float
        w_du on the squared track-speed increments (s^2/m^2).
    constraint_weight : float
        w_c on the part of a sample the limits cut off (s/m).
    seed : int
        Seed of the sampling generator (reseeded by ``reset()``).
    """

    name: str = param("mppi", Text())
    samples: int = param(1000, Integer(1))
    horizon_steps: int = param(20, Integer(1))
    iterations: int = param(1, Integer(1))
    temperature: float = param(1.0, POSITIVE)
    speed_noise_mps: float = param(0.05, NON_NEGATIVE)
    yaw_rate_noise_radps: float = param(0.1, NON_NEGATIVE)
    path_weight: float = param(400.0, NON_NEGATIVE)
    progress_weight: float = param(100.0, NON_NEGATIVE)
    heading_weight: float = param(10.0, NON_NEGATIVE)
    smoothness_weight: float = param(20.0, NON_NEGATIVE)
    constraint_weight: float = param(0.0, NON_NEGATIVE)
    seed: int = param(0, Integer(0))


@dataclass(frozen=True)
class MppiResult:
    """One MPPI optimisation.

    Attributes
    ----------
    plan : ndarray, shape (N, 2)
        The weighted track-speed sequence (m/s).
    cost : float
        The critics' cost of the plan itself.
    min_sample_cost : float
        The lowest sample cost of the last iteration.
    effective_samples : float
        ``1 / sum w_k^2`` of the last iteration's weights (1: one sample dominates).
    predicted_poses : ndarray, shape (N + 1, 3)
        The plan's pose trajectory from the pose estimate.
    """

    plan: np.ndarray
    cost: float
    min_sample_cost: float
    effective_samples: float
    predicted_poses: np.ndarray


class MppiLaw(BaselineLaw):
    """The MPPI law (module docstring); the supervisor's :class:`TrackingLaw`.

    Takes the arguments of :class:`~trackmpc.control.baselines.common.BaselineLaw`; the rollout step
    is the control period, so the shifted plan lines up with the next step.
    """

    def __init__(self, *args: Any) -> None:
        super().__init__(*args)
        self._rng = np.random.default_rng(self.config.seed)

    def reset(self) -> None:
        """Reseed the sampling generator."""
        self._rng = np.random.default_rng(self.config.seed)

    # -- model ---------------------------------------------------------------------------------
    # Sequences are stored track-major and time-major, ``u[track, step, sample]`` (2, N, K), so
    # every per-step slice and every (N, K) array the rollout and the critics use is contiguous.
    def _icr(self, slip_k: np.ndarray, v_l: np.ndarray, v_r: np.ndarray) -> ICR:
        slip_map = self.shaper.slip_map
        if slip_map is None or not np.any(slip_k):
            return self.shaper.ideal_icr
        return slip_map.icr(slip_k, v_l, v_r)

    def _relative_rollout(
        self, theta0: float, u: np.ndarray, slip_k: np.ndarray, attitude: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Displacements from the start ``(x - x0, y - y0, theta - theta0)`` after each step of
        ``u`` (2, N, K), each (N, K), in float32 (module docstring, step 4)."""
        dt = np.float32(self.period_s)
        u32 = u.astype(np.float32)
        v_l, v_r = u32[0], u32[1]
        icr = self._icr(slip_k, v_l, v_r)
        omega = body_velocity(v_l, v_r, icr)[2]
        turned = np.cumsum(omega, axis=0, dtype=np.float32)
        turned *= dt
        heading = np.empty_like(turned)
        heading[0] = theta0
        heading[1:] = turned[:-1]
        heading[1:] += np.float32(theta0)
        xdot, ydot, _ = pose_rate_expr(
            heading, v_l, v_r, icr, float(attitude[0]), float(attitude[1])
        )
        dx = np.cumsum(xdot, axis=0, dtype=np.float32)
        dx *= dt
        dy = np.cumsum(ydot, axis=0, dtype=np.float32)
        dy *= dt
        return dx, dy, turned

    def rollout(
        self, pose: np.ndarray, u: np.ndarray, slip_k: np.ndarray, attitude: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Poses after each step of the sequences ``u`` (2, N, K) from ``pose``: ``x, y, theta``,
        each (N, K) (forward Euler, Eq. 13, of Eq. 4; computed as float32 displacements from
        the start, which keeps them within 1e-6 m of a float64 integration)."""
        dx, dy, turned = self._relative_rollout(float(pose[2]), u, slip_k, attitude)
        return (
            pose[0] + dx.astype(float),
            pose[1] + dy.astype(float),
            pose[2] + turned.astype(float),
        )

    def costs(
        self, situation: Situation, ref: ReferenceSample, u: np.ndarray, raw: np.ndarray | None
    ) -> tuple[np.ndarray, tuple[np.ndarray, np.ndarray, np.ndarray]]:
        """Critics' cost of each sequence ``u`` (2, N, K), ``raw`` its inversion before the
        limits (same shape; None: no constraint critic): the costs (K,) and the rollout's
        displacements from the start ``(dx, dy, dtheta)``, each (N, K) (float32: module
        docstring, step 4)."""
        cfg = self.config
        pose = situation.pose
        moves = self._relative_rollout(float(pose[2]), u, situation.slip_k, situation.attitude)
        dx, dy, turned = moves
        f32 = np.float32
        th_r = ref.theta_rad[1:]
        c, s = np.cos(th_r).astype(f32)[:, None], np.sin(th_r).astype(f32)[:, None]
        ex = dx - (ref.x_m[1:] - pose[0]).astype(f32)[:, None]
        ey = dy - (ref.y_m[1:] - pose[1]).astype(f32)[:, None]
        e_lat = c * ey - s * ex
        e_lon = c * ex + s * ey
        # heading error with the start's 2 pi offset removed, not wrapped inside the horizon
        start = float(wrap_angle(pose[2] - th_r[0]))
        e_head = turned - (th_r - th_r[0] - start).astype(f32)[:, None]
        last = np.asarray(situation.last_u, dtype=float)[:, None, None]
        du = np.diff(u, axis=1, prepend=np.broadcast_to(last, (2, 1, u.shape[2])))
        total = cfg.path_weight * np.einsum("nk,nk->k", e_lat, e_lat).astype(float)
        total += cfg.progress_weight * np.einsum("nk,nk->k", e_lon, e_lon)
        total += cfg.heading_weight * np.einsum("nk,nk->k", e_head, e_head)
        total += cfg.smoothness_weight * np.einsum("tnk,tnk->k", du, du)
        if raw is not None:
            total += cfg.constraint_weight * np.abs(u - raw).sum(axis=(0, 1))
        return total, moves

    # -- sampling --------------------------------------------------------------------------------
    def nominal(self, situation: Situation, ref: ReferenceSample) -> np.ndarray:
        """The sequence to sample around, shape (N, 2) (module docstring, step 1)."""
        n = self.config.horizon_steps
        shifted = situation.shifted_plan
        if shifted is not None and shifted.shape == (n, 2) and np.all(np.isfinite(shifted)):
            return np.asarray(shifted, dtype=float)
        v_r = ref.speed_mps[:n]
        return self.shaper.track_speeds(v_r, v_r * ref.curvature_per_m[:n], situation.slip_k)

    def sample(
        self, situation: Situation, nominal: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray | None]:
        """Sampled sequences inside the limits and their raw inversions (None when the
        constraint critic is off), each (2, N, K) (steps 2-3; sample 0 is the nominal; the
        noise is drawn in float32)."""
        cfg, shaper, k = self.config, self.shaper, situation.slip_k
        n, n_samples = cfg.horizon_steps, cfg.samples
        v0, _, w0 = body_velocity(
            nominal[:, 0], nominal[:, 1], self._icr(k, nominal[:, 0], nominal[:, 1])
        )
        noise = self._rng.standard_normal((2, n, n_samples), dtype=np.float32)
        noise[:, :, 0] = 0.0
        v = v0[:, None] + cfg.speed_noise_mps * noise[0]
        omega = w0[:, None] + cfg.yaw_rate_noise_radps * noise[1]
        # the raw inversion only feeds the constraint critic
        raw = np.stack(shaper.invert(v, omega, k)) if cfg.constraint_weight > 0 else None
        shaped = np.stack(shaper.shape(v, omega, k))
        u = np.empty_like(shaped)
        last = np.broadcast_to(np.asarray(situation.last_u, dtype=float)[:, None], (2, n_samples))
        for i in range(n):
            last = u[:, i] = enforce(shaped[:, i], last, self.limits)
        return u, raw

    def optimise(self, situation: Situation) -> MppiResult:
        """Steps 1-6 for one situation."""
        cfg = self.config
        ref = self.reference.horizon(situation.tau_s, cfg.horizon_steps, self.period_s)
        plan = self.nominal(situation, ref)
        min_cost, n_eff = np.inf, 1.0
        for _ in range(cfg.iterations):
            u, raw = self.sample(situation, plan)
            cost = self.costs(situation, ref, u, raw)[0]
            cost = np.where(np.isfinite(cost), cost, np.inf)
            min_cost = float(np.min(cost))
            if not np.isfinite(min_cost):
                raise FloatingPointError("every MPPI sample has a non-finite cost")
            weights = np.exp(-(cost - min_cost) / cfg.temperature)
            weights /= weights.sum()
            n_eff = float(1.0 / np.sum(weights * weights))
            plan = (u @ weights).T
        return self.result(situation, plan, min_cost, n_eff, ref)

    def result(
        self,
        situation: Situation,
        plan: np.ndarray,
        min_cost: float = np.nan,
        n_eff: float = np.nan,
        ref: ReferenceSample | None = None,
    ) -> MppiResult:
        """An :class:`MppiResult` for ``plan`` (N, 2): its own cost and pose trajectory."""
        if ref is None:
            ref = self.reference.horizon(situation.tau_s, self.config.horizon_steps, self.period_s)
        u = np.ascontiguousarray(plan.T)[:, :, None]
        cost, moves = self.costs(situation, ref, u, None)
        start = np.asarray(situation.pose, dtype=float)
        steps = np.stack([m[:, 0] for m in moves], axis=1).astype(float) + start
        poses = np.vstack([start[None, :], steps])
        return MppiResult(
            plan=plan,
            cost=float(cost[0]),
            min_sample_cost=min_cost,
            effective_samples=n_eff,
            predicted_poses=poses,
        )

    def compute(self, situation: Situation) -> LawOutput:
        """One MPPI step (the supervisor's :class:`TrackingLaw` protocol)."""
        fallback = feedforward(
            self.shaper, self.reference.sample(situation.tau_s), situation.slip_k
        )
        try:
            result = self.optimise(situation)
        except Exception as exc:  # a law error is a fault, not a crash
            _LOG.warning("MPPI step failed: %s", exc)
            return LawOutput(u=None, fallback=fallback, faults=["law_exception"])
        return LawOutput(
            u=result.plan[0],
            plan=result.plan,
            fallback=fallback,
            iterations=self.config.iterations,
            predicted_poses=result.predicted_poses,
        )


class MppiController(BaselineController):
    """MPPI sampling controller in the style of Nav2's MPPI (1000 rollouts of the ICR model over
    2 s; path, progress, heading, smoothness and constraint critics)."""

    config_class = MppiConfig
    law_class = MppiLaw
