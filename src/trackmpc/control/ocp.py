"""The NMPC optimal-control problem of the paper (Sec. 2.3, Eq. 11, constraints 21-22).

Problem (single shooting over the inputs; the model of Eq. 13 is eliminated)::

    min_{u_0..u_{Nc-1}, eps}  sum_{i=1..Np} ||xi_{k+i} - xi^r_{k+i}||^2_Q
                             + sum_{i=0..Nc-1} ||u_{k+i} - u_ref,k+i||^2_R
                             + sum_{i=0..Nc-1} ||u_{k+i} - u_{k+i-1}||^2_S
                             + rho eps^2 + rho_1 eps
    s.t.  xi_{k+i+1} = xi_{k+i} + f(xi_{k+i}, u_{k+i}; k_slip, beta_i, gamma_i) Ts   (Eq. 13)
          u_{k+i} = u_{k+Nc-1} for i >= Nc                        (inputs held after Nc)
          |u_{k+i}| <= v_max                                      (Eq. 21, hard)
          |u_{k+i} - u_{k+i-1}| <= dv_max + eps,  eps >= 0         (Eq. 22, softened)

with u_{k-1} the last applied command, heading errors wrapped, Np = 12, Nc = 3, Ts = 0.1 s,
Q = diag(50, 50, 10), R = diag(2, 2), S = diag(5, 5) (Table 2).

Slack.  The paper's quadratic penalty rho eps^2 alone is not exact: with an active increment
constraint it always leaves eps = lambda / (2 rho) > 0.  The added linear term rho_1 eps makes the
penalty exact (Fletcher): for rho_1 larger than the constraint's multiplier, eps = 0 whenever the
hard problem is feasible, and eps > 0 only when it is not (for example when the last applied
command lies outside the amplitude limits by more than one increment).

Parameterisation.  Everything that changes from step to step is a parameter of one compiled
problem: the measured pose, the last command, the reference poses, the input reference, the
roll/pitch over the horizon and the six slip parameters k1..k6 of Eq. 5 (the ICR geometry inside
the model is the slip map of the current estimate, evaluated at each predicted input).  Planar
prediction is the same problem with zero attitude, and the ideal ICR is k = 0, so every controller
variant shares one solver; nothing is rebuilt at run time.

Solvers (:class:`SolverKind`).  ``gauss_newton`` (default): an SQP with the Gauss-Newton Hessian
of the least-squares cost, whose QPs are solved by DAQP through CasADi's ``conic`` interface and
whose iterates stay feasible (the constraints are linear), with a backtracking line search on the
cost.  ``rti``: one such iteration per step (real-time iteration).  ``sqp``: CasADi's
``sqpmethod`` with an exact Hessian and a choice of QP solver.  ``ipopt``: the reference
interior-point solver.  All evaluate through preallocated buffers (:mod:`trackmpc.fastfn`) and
the residual functions are JIT-compiled when a C compiler exists.
"""

from __future__ import annotations

import functools
import math
import time
from collections.abc import Callable
from dataclasses import dataclass
from enum import Enum
from typing import Any

import casadi as ca
import numpy as np

from trackmpc._validate import (
    NON_NEGATIVE,
    POSITIVE,
    POSITIVE_INT,
    Choice,
    InstanceOf,
    Validated,
    Vector,
    param,
)
from trackmpc.fastfn import FastFunction, JitMode, compile_function
from trackmpc.kinematics import Integrator, discrete_step, wrap_angle
from trackmpc.limits import InputLimits
from trackmpc.slip import N_PARAMS, SlipMap

__all__ = ["OcpConfig", "OcpParameters", "OcpSolution", "QpSolver", "SolverKind", "TrackingOcp"]


class SolverKind(str, Enum):
    """How the OCP is solved."""

    GAUSS_NEWTON = "gauss_newton"  # Gauss-Newton SQP + DAQP, converged (real-time default)
    RTI = "rti"  # one Gauss-Newton SQP iteration per control step
    SQP = "sqp"  # CasADi sqpmethod, exact Hessian
    IPOPT = "ipopt"  # reference interior-point solver


class QpSolver(str, Enum):
    """QP solvers shipped with the CasADi wheel that suit this dense 7-variable QP."""

    DAQP = "daqp"
    QRQP = "qrqp"
    OSQP = "osqp"
    QPOASES = "qpoases"


@dataclass(frozen=True, kw_only=True)
class OcpConfig(Validated):
    """Settings of the NMPC problem; defaults are the paper's Table 2 unless noted.

    Parameters
    ----------
    horizon_steps : int
        Np = 12 (Table 2).
    control_steps : int
        Nc = 3 (Table 2); inputs are held after Nc.
    period_s : float
        Ts = 0.1 s (Table 2).
    q_weights, r_weights, s_weights : tuple of float
        diag(Q) = (50, 50, 10), diag(R) = (2, 2), diag(S) = (5, 5) (Table 2).
    limits : InputLimits
        Eq. 21-22 bounds, Table 2 (0.6 m/s, 0.1 m/s per period).
    slack_weight : float
        rho of Eq. 11 (quadratic slack penalty).
    slack_linear_weight : float
        rho_1, the exact-penalty term (beyond the paper, see the module docstring).
    integrator : Integrator
        Prediction discretisation; forward Euler is Eq. 13.
    solver : SolverKind
    qp_solver : QpSolver
        QP solver of the Gauss-Newton SQP / RTI and of ``sqp``.
    max_iterations : int
        Iteration cap of the SQP methods (IPOPT: 200).
    step_tolerance : float
        Gauss-Newton stops when the largest change of an input is below this (m/s).
    jit : JitMode
    """

    horizon_steps: int = param(12, POSITIVE_INT)  # Table 2: Np
    control_steps: int = param(3, POSITIVE_INT)  # Table 2: Nc
    period_s: float = param(0.1, POSITIVE)  # Table 2: Ts
    q_weights: tuple[float, float, float] = param((50.0, 50.0, 10.0), Vector(NON_NEGATIVE, 3))
    r_weights: tuple[float, float] = param((2.0, 2.0), Vector(NON_NEGATIVE, 2))  # Table 2
    s_weights: tuple[float, float] = param((5.0, 5.0), Vector(NON_NEGATIVE, 2))  # Table 2
    limits: InputLimits = param(constraint=InstanceOf(InputLimits), factory=InputLimits)
    slack_weight: float = param(1e3, POSITIVE)
    slack_linear_weight: float = param(1e5, POSITIVE)
    integrator: Integrator = param(Integrator.EULER, Choice(Integrator))  # Eq. 13
    solver: SolverKind = param(SolverKind.GAUSS_NEWTON, Choice(SolverKind))
    qp_solver: QpSolver = param(QpSolver.DAQP, Choice(QpSolver))
    max_iterations: int = param(30, POSITIVE_INT)
    step_tolerance: float = param(1e-9, POSITIVE)
    jit: JitMode = param(JitMode.AUTO, Choice(JitMode))

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.control_steps > self.horizon_steps:
            self._reject("control_steps", f"<= horizon_steps = {self.horizon_steps}")

    @property
    def n_decision(self) -> int:
        """Number of decision variables: 2 Nc inputs + the slack."""
        return 2 * self.control_steps + 1


@dataclass(frozen=True)
class OcpParameters:
    """Everything the OCP needs at one control step.

    Attributes
    ----------
    pose : ndarray, shape (3,)
        Initial state xi_k = [x, y, theta].
    last_input : ndarray, shape (2,)
        u_{k-1}, the last applied command (m/s).
    reference_poses : ndarray, shape (Np, 3)
        xi^r_{k+1..k+Np}.
    input_reference : ndarray, shape (Nc, 2)
        u_ref,k..k+Nc-1 (zero for the conventional NMPC, the feed-forward for the improved).
    attitude : ndarray, shape (Np, 2)
        [pitch, roll] used for prediction step i -> i+1 (zeros: planar model).
    slip_k : ndarray, shape (6,)
        k1..k6 of Eq. 5 (zeros: ideal ICR).
    """

    pose: np.ndarray
    last_input: np.ndarray
    reference_poses: np.ndarray
    input_reference: np.ndarray
    attitude: np.ndarray
    slip_k: np.ndarray


@dataclass(frozen=True)
class OcpSolution:
    """Result of one OCP solve.

    Attributes
    ----------
    z : ndarray, shape (2 Nc + 1,)
        Decision vector [u_0, ..., u_{Nc-1}, eps].
    inputs : ndarray, shape (Nc, 2)
    slack : float
    cost : float
        Objective of Eq. 11 (with the exact-penalty term).
    iterations : int
    success : bool
        Converged (or, for RTI, the single iteration succeeded).
    status : str
        Solver message.
    predicted_poses : ndarray, shape (Np + 1, 3)
    solve_time_s : float
    """

    z: np.ndarray
    inputs: np.ndarray
    slack: float
    cost: float
    iterations: int
    success: bool
    status: str
    predicted_poses: np.ndarray
    solve_time_s: float

    def horizon_inputs(self, horizon_steps: int) -> np.ndarray:
        """Inputs over the whole prediction horizon (held after Nc), shape (Np, 2)."""
        nc = self.inputs.shape[0]
        idx = np.minimum(np.arange(horizon_steps), nc - 1)
        return self.inputs[idx]


@dataclass(frozen=True)
class _Layout:
    """Offsets of the blocks in the flat parameter vector."""

    np_: int
    nc: int

    @property
    def sizes(self) -> dict[str, int]:
        return {
            "pose": 3,
            "last_input": 2,
            "reference": 3 * self.np_,
            "input_ref": 2 * self.nc,
            "attitude": 2 * self.np_,
            "slip_k": N_PARAMS,
            "q": 3,
            "r": 2,
            "s": 2,
            "slack": 2,
            "limits": 2,
        }

    def slices(self) -> dict[str, slice]:
        out, start = {}, 0
        for name, size in self.sizes.items():
            out[name] = slice(start, start + size)
            start += size
        return out

    @property
    def total(self) -> int:
        return sum(self.sizes.values())


def _symbolic_problem(
    config: OcpConfig, slip_map: SlipMap
) -> tuple[ca.SX, ca.SX, ca.SX, ca.SX, ca.SX]:
    """Decision z, parameters p, least-squares residual r(z, p), linear cost term, poses."""
    np_, nc = config.horizon_steps, config.control_steps
    layout = _Layout(np_, nc)
    sl = layout.slices()
    z = ca.SX.sym("z", config.n_decision)
    p = ca.SX.sym("p", layout.total)
    pose = p[sl["pose"]]
    u_prev = p[sl["last_input"]]
    ref = ca.reshape(p[sl["reference"]], 3, np_)
    u_ref = ca.reshape(p[sl["input_ref"]], 2, nc)
    att = ca.reshape(p[sl["attitude"]], 2, np_)
    k = p[sl["slip_k"]]
    sq_q, sq_r, sq_s = (ca.sqrt(p[sl[n]]) for n in ("q", "r", "s"))
    rho, rho_1 = p[sl["slack"]][0], p[sl["slack"]][1]
    u = ca.reshape(z[: 2 * nc], 2, nc)
    eps = z[2 * nc]

    residuals, poses = [], [pose]
    for i in range(np_):
        u_i = u[:, min(i, nc - 1)]
        icr = slip_map.icr(k, u_i[0], u_i[1])
        pose = discrete_step(
            pose, u_i, icr, config.period_s, att[0, i], att[1, i], config.integrator
        )
        poses.append(pose)
        err = ca.vertcat(pose[0] - ref[0, i], pose[1] - ref[1, i], wrap_angle(pose[2] - ref[2, i]))
        residuals.append(sq_q * err)
    previous = u_prev
    for i in range(nc):
        residuals.append(sq_r * (u[:, i] - u_ref[:, i]))
        residuals.append(sq_s * (u[:, i] - previous))
        previous = u[:, i]
    residuals.append(ca.sqrt(rho) * eps)
    return z, p, ca.vertcat(*residuals), rho_1 * eps, ca.horzcat(*poses)


def _increment_matrix(nc: int) -> np.ndarray:
    """Rows of the softened increment constraints (Eq. 22) on z = [u_0..u_{Nc-1}, eps].

    For each step i and track j two rows: ``u_i,j - u_{i-1},j - eps <= dv`` and
    ``u_i,j - u_{i-1},j + eps >= -dv`` (u_{-1} enters through the bounds).
    """
    n = 2 * nc + 1
    rows = []
    for i in range(nc):
        for j in range(2):
            base = np.zeros(n)
            base[2 * i + j] = 1.0
            if i > 0:
                base[2 * (i - 1) + j] = -1.0
            upper, lower = base.copy(), base.copy()
            upper[-1], lower[-1] = -1.0, 1.0
            rows += [upper, lower]
    return np.array(rows)


def _symbolic_preparation(config: OcpConfig, z_raw: ca.SX, p: ca.SX) -> list[ca.SX]:
    """Project an input guess onto the constraints and form the bounds of Eqs. 21-22.

    Amplitudes are clipped; the slack takes the increment excess, so any guess becomes feasible.
    Returns ``[z, lbx, ubx, lba, uba]``; the first increment is measured from u_{k-1}.
    """
    sl = _Layout(config.horizon_steps, config.control_steps).slices()
    v, dv = p[sl["limits"]][0], p[sl["limits"]][1]
    u_prev = p[sl["last_input"]]
    nc, n = config.control_steps, config.n_decision
    u = ca.fmin(ca.fmax(z_raw[: 2 * nc], -v), v)
    prev = ca.vertcat(u_prev, u[: 2 * (nc - 1)])
    eps = ca.fmax(ca.fmax(ca.mmax(ca.fabs(u - prev)) - dv, 0.0), z_raw[2 * nc])
    lbx = ca.vertcat(-v * ca.SX.ones(n - 1), 0.0)
    ubx = ca.vertcat(v * ca.SX.ones(n - 1), ca.inf)
    upper: list[ca.SX | float] = []
    lower: list[ca.SX | float] = []
    for i in range(nc):
        for j in range(2):
            shift = u_prev[j] if i == 0 else 0.0
            upper += [dv + shift, ca.inf]  # row 'u - u_prev - eps <= dv'
            lower += [-ca.inf, -dv + shift]  # row 'u - u_prev + eps >= -dv'
    return [ca.vertcat(u, eps), lbx, ubx, ca.vertcat(*lower), ca.vertcat(*upper)]


@functools.lru_cache(maxsize=8)
def _compiled_functions(config: OcpConfig, slip_map: SlipMap) -> dict:
    """Build (and JIT-compile) the OCP functions once per process and configuration.

    ``iteration(z_raw, p)`` is one Gauss-Newton SQP iteration as a single CasADi graph: project
    the iterate and form the bounds (JIT-compiled SX), linearise the least-squares cost (JIT SX:
    cost, gradient and ``2 J^T J``) and solve the QP for the new iterate.  Through a buffer this
    is one C call per iteration (13 us measured, against ~80 us for the same steps in NumPy).
    ``evaluate(z, p)`` gives the cost and the predicted poses.
    """
    z, p, r, lin, poses = _symbolic_problem(config, slip_map)
    jac = ca.jacobian(r, z)
    cost = ca.dot(r, r) + lin
    grad = 2.0 * ca.mtimes(jac.T, r) + ca.gradient(lin, z)
    hess = 2.0 * ca.mtimes(jac.T, jac)
    linearise = compile_function(
        ca.Function("ocp_linearise", [z, p], [cost, grad, hess]), config.jit
    )
    prep = compile_function(
        ca.Function("ocp_prepare", [z, p], _symbolic_preparation(config, z, p)), config.jit
    )
    evaluate = compile_function(ca.Function("ocp_evaluate", [z, p], [cost, poses]), config.jit)
    a = _increment_matrix(config.control_steps)
    n = config.n_decision
    qp = ca.conic(
        "ocp_qp",
        config.qp_solver.value,
        {"h": ca.Sparsity.dense(n, n), "a": ca.Sparsity.dense(*a.shape)},
        _qp_options(config.qp_solver),
    )
    z_mx, p_mx = ca.MX.sym("z", n), ca.MX.sym("p", p.numel())
    z_proj, lbx, ubx, lba, uba = prep(z_mx, p_mx)
    cost_mx, grad_mx, hess_mx = linearise(z_proj, p_mx)
    x = qp(
        h=hess_mx,
        g=grad_mx - ca.mtimes(hess_mx, z_proj),
        a=ca.DM(a),
        lbx=lbx,
        ubx=ubx,
        lba=lba,
        uba=uba,
    )["x"]
    iteration = ca.Function(
        "ocp_iteration",
        [z_mx, p_mx],
        [z_proj, cost_mx, x, ca.mmax(ca.fabs(x - z_proj)), ca.dot(grad_mx, x - z_proj)],
    )
    return {
        "iteration": iteration,
        "evaluate": evaluate,
        "prepare": prep,
        "nlp_x": z,
        "nlp_p": p,
        "nlp_f": cost,
        "a": a,
    }


def _qp_options(qp: QpSolver) -> dict:
    if qp is QpSolver.QRQP:
        return {"print_iter": False, "print_header": False, "error_on_fail": False}
    if qp is QpSolver.OSQP:
        return {
            "osqp": {
                "verbose": False,
                "eps_abs": 1e-11,
                "eps_rel": 1e-11,
                "polish": True,
                "max_iter": 20000,
            },
            "error_on_fail": False,
        }
    if qp is QpSolver.QPOASES:
        return {"printLevel": "none", "error_on_fail": False}
    return {"error_on_fail": False}


class TrackingOcp:
    """The compiled NMPC problem with its solvers (see the module docstring).

    Parameters
    ----------
    config : OcpConfig
    slip_map : SlipMap
        Eq. 5 map used inside the prediction model (its gauge must be the vehicle's).
    clock : callable, optional
        Monotonic clock in seconds for solve times and deadlines (default ``time.perf_counter``).
    """

    def __init__(
        self,
        config: OcpConfig | None = None,
        slip_map: SlipMap | None = None,
        clock: Callable[[], float] | None = None,
    ) -> None:
        self.config = config if config is not None else OcpConfig()
        self._clock = clock if clock is not None else time.perf_counter
        self.slip_map = slip_map if slip_map is not None else SlipMap()
        self._layout = _Layout(self.config.horizon_steps, self.config.control_steps)
        self._slices = self._layout.slices()
        fns = _compiled_functions(self.config, self.slip_map)
        self._iteration = FastFunction(fns["iteration"])
        self._evaluate = FastFunction(fns["evaluate"])
        self._prepare = FastFunction(fns["prepare"])
        self._a = fns["a"]
        self._nlp_cache: dict[str, ca.Function] = {}
        self._nlp_symbols = (fns["nlp_x"], fns["nlp_p"], fns["nlp_f"])

    @property
    def increment_rows(self) -> np.ndarray:
        """Rows A of the softened increment constraints ``lba <= A z <= uba`` (Eq. 22)."""
        return self._a.copy()

    def _nlp(self, kind: SolverKind) -> ca.Function:
        solver = self._nlp_cache.get(kind.value)
        if solver is not None:
            return solver
        x, p, f = self._nlp_symbols
        nlp = {"x": x, "p": p, "f": f, "g": ca.mtimes(ca.DM(self._a), x)}
        if kind is SolverKind.IPOPT:
            opts: dict[str, Any] = {
                "ipopt.print_level": 0,
                "ipopt.sb": "yes",
                "print_time": False,
                "ipopt.bound_relax_factor": 0.0,
                "ipopt.honor_original_bounds": "yes",
                "ipopt.tol": 1e-12,
                "ipopt.acceptable_tol": 1e-10,
                "ipopt.max_iter": 200,
                "error_on_fail": False,
            }
            fn = ca.nlpsol("ocp_ipopt", "ipopt", nlp, opts)
        else:
            qp = self.config.qp_solver
            opts = {
                "qpsol": qp.value,
                "qpsol_options": _qp_options(qp),
                "print_header": False,
                "print_iteration": False,
                "print_time": False,
                "print_status": False,
                "max_iter": self.config.max_iterations,
                "tol_pr": 1e-12,
                "tol_du": 1e-10,
                "error_on_fail": False,
            }
            fn = ca.nlpsol("ocp_sqp", "sqpmethod", nlp, opts)
        self._nlp_cache[kind.value] = fn
        return fn

    # -- parameters and bounds ------------------------------------------------------------
    def pack(self, params: OcpParameters) -> np.ndarray:
        """The flat parameter vector of the compiled problem."""
        c = self.config
        return np.concatenate(
            [
                np.asarray(params.pose, dtype=float).ravel(),
                np.asarray(params.last_input, dtype=float).ravel(),
                # (Np, 3) row-major = 3xNp col-major
                np.asarray(params.reference_poses, dtype=float).ravel(),
                np.asarray(params.input_reference, dtype=float).ravel(),
                np.asarray(params.attitude, dtype=float).ravel(),
                np.asarray(params.slip_k, dtype=float).ravel(),
                c.q_weights,
                c.r_weights,
                c.s_weights,
                (c.slack_weight, c.slack_linear_weight),
                (c.limits.max_speed_mps, c.limits.max_increment_mps),
            ]
        )

    def prepare(
        self, guess: np.ndarray, params: OcpParameters | np.ndarray
    ) -> tuple[np.ndarray, ...]:
        """The feasible start and the bounds of Eqs. 21-22: ``(z0, lbx, ubx, lba, uba)``.

        One source for the constraints: the same compiled function projects every Gauss-Newton
        iterate, so the NLP solvers (SQP, IPOPT) see exactly the real-time solver's bounds.
        Amplitudes are clipped; the slack takes the increment excess, so any guess becomes
        feasible; the first increment is measured from ``params.last_input``.
        """
        p = params if isinstance(params, np.ndarray) else self.pack(params)
        z_raw = np.append(np.asarray(guess, dtype=float).ravel(), 0.0)
        fn = self._prepare
        fn.set(0, z_raw)
        fn.set(1, p)
        fn.eval()
        return tuple(np.array(fn.out(i)).ravel() for i in range(5))

    def feasible_start(self, guess: np.ndarray, params: OcpParameters | np.ndarray) -> np.ndarray:
        """Project an input guess onto the constraints (the first output of :meth:`prepare`)."""
        return self.prepare(guess, params)[0]

    # -- evaluation -----------------------------------------------------------------------
    def evaluate(
        self, z: np.ndarray, params: OcpParameters | np.ndarray
    ) -> tuple[float, np.ndarray]:
        """Objective and predicted poses (Np + 1, 3) of a decision vector."""
        p = params if isinstance(params, np.ndarray) else self.pack(params)
        fn = self._evaluate
        fn.set(0, z)
        fn.set(1, p)
        fn.eval()
        return float(fn.out(0)[0]), np.array(fn.out(1)).T

    def solve(
        self,
        params: OcpParameters,
        initial_inputs: np.ndarray,
        solver: SolverKind | None = None,
        deadline_s: float = math.inf,
    ) -> OcpSolution:
        """Solve from an initial input guess (shape (Nc, 2)); never raises for numeric trouble.

        ``deadline_s`` stops the iterative methods once exceeded (the last feasible iterate is
        returned with ``success = False`` and status ``"deadline"``).
        """
        kind = SolverKind(solver) if solver is not None else self.config.solver
        start = self._clock()
        p = self.pack(params)
        nc = self.config.control_steps
        if kind in (SolverKind.GAUSS_NEWTON, SolverKind.RTI):
            max_it = 1 if kind is SolverKind.RTI else self.config.max_iterations
            z0 = np.append(np.asarray(initial_inputs, dtype=float).ravel(), 0.0)
            z, cost, it, ok, status = self._sqp(z0, p, max_it, start, deadline_s)
        else:
            z0, *bounds = self.prepare(initial_inputs, p)
            z, cost, it, ok, status = self._nlpsol(kind, z0, p, tuple(bounds))
        poses = self.evaluate(z, p)[1]
        return OcpSolution(
            z=z,
            inputs=z[: 2 * nc].reshape(nc, 2),
            slack=float(z[-1]),
            cost=cost,
            iterations=it,
            success=ok,
            status=status,
            predicted_poses=poses,
            solve_time_s=self._clock() - start,
        )

    def _sqp(
        self, z: np.ndarray, p: np.ndarray, max_iterations: int, start: float, deadline_s: float
    ) -> tuple[np.ndarray, float, int, bool, str]:
        """Gauss-Newton SQP; the constraints are linear, so iterates stay feasible and the cost
        is the merit function of an Armijo backtracking line search."""
        fn = self._iteration
        fn.set(1, p)

        def iterate(z_at: np.ndarray) -> tuple[np.ndarray, float, np.ndarray, float, float]:
            fn.set(0, z_at)
            fn.eval()
            return (
                np.array(fn.out(0)),
                float(fn.out(1)[0]),
                np.array(fn.out(2)),
                float(fn.out(3)[0]),
                float(fn.out(4)[0]),
            )

        z, cost, z_qp, step_inf, slope = iterate(z)  # z: the projected, feasible initial guess
        if not (math.isfinite(cost) and math.isfinite(step_inf)):
            return z, cost, 0, False, "non-finite cost or QP failure at the initial guess"
        tol = self.config.step_tolerance
        for it in range(1, max_iterations + 1):
            if step_inf <= tol:
                return z, cost, it - 1, True, "converged"
            alpha, z_try = 1.0, z_qp
            while True:  # Armijo backtracking; convex combinations of feasible points are feasible
                z_try, cost_try, z_qp_try, step_try, slope_try = iterate(z_try)
                # (the rounding allowance stops a spurious backtrack next to the optimum)
                if (
                    cost_try <= cost + 1e-4 * alpha * slope + 1e-10 * (1.0 + abs(cost))
                    or alpha < 1e-3
                ):
                    break
                alpha *= 0.5
                z_try = z + alpha * (z_qp - z)
            if not (math.isfinite(cost_try) and math.isfinite(step_try)):
                return z, cost, it, False, "non-finite cost or QP failure"
            z, cost, z_qp, step_inf, slope = z_try, cost_try, z_qp_try, step_try, slope_try
            if max_iterations == 1:
                return z, cost, 1, True, "rti"
            if self._clock() - start > deadline_s:
                return z, cost, it, False, "deadline"
        return z, cost, max_iterations, False, "max_iterations"

    def _nlpsol(
        self, kind: SolverKind, z0: np.ndarray, p: np.ndarray, bounds: tuple[np.ndarray, ...]
    ) -> tuple[np.ndarray, float, int, bool, str]:
        solver = self._nlp(kind)
        lbx, ubx, lba, uba = bounds
        sol = solver(x0=z0, p=p, lbx=lbx, ubx=ubx, lbg=lba, ubg=uba)
        z = np.asarray(sol["x"]).ravel()
        cost = float(sol["f"])
        stats = solver.stats()
        ok = bool(stats.get("success", False))
        it = int(stats.get("iter_count", 0))
        return (
            z,
            cost,
            it,
            ok and bool(np.all(np.isfinite(z))),
            str(stats.get("return_status", "")),
        )
