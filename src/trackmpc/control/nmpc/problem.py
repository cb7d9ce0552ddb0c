"""The NMPC problem of :mod:`trackmpc.control.nmpc.ocp` as CasADi graphs, built and compiled once.

* :class:`Layout`: the flat parameter vector p = [pose (3), last input (2), reference poses
  (3 Np), input reference (2 Nc), attitude (2 Np), k1..k6, speed scale s, diag Q (3),
  diag R (2), diag S (2), slack weights (rho, rho_1), limits (v_max, dv_max)];
* :func:`symbolic_problem`: the least-squares residual r(z, p) of Eq. 11 by single shooting
  over the inputs z = [u_0..u_{Nc-1}, eps] through the model of Eq. 13 (the ICR geometry of
  Eq. 5 at each predicted input), so the cost is ||r||^2 + rho_1 eps;
* :func:`increment_matrix` and :func:`symbolic_preparation`: the linear constraints of
  Eqs. 21-22 and the projection of a guess onto them;
* :func:`compiled_functions`: one Gauss-Newton SQP iteration as a single (JIT-compiled) CasADi
  function, and the cost/poses evaluation.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import casadi as ca
import numpy as np

from trackmpc.control.nmpc.config import ErrorFrame, OcpConfig, QpSolver
from trackmpc.estimation.lm import N_PARAMS
from trackmpc.fastfn import compile_function
from trackmpc.model.kinematics import wrap_angle
from trackmpc.model.slip_map import SlipMap

__all__ = [
    "Layout",
    "compiled_functions",
    "increment_matrix",
    "qp_options",
    "symbolic_preparation",
    "symbolic_problem",
]


@dataclass(frozen=True)
class Layout:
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
            "speed_scale": 1,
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


def symbolic_problem(
    config: OcpConfig, slip_map: SlipMap
) -> tuple[ca.SX, ca.SX, ca.SX, ca.SX, ca.SX]:
    """Decision z, parameters p, least-squares residual r(z, p), linear cost term, poses."""
    np_, nc = config.horizon_steps, config.control_steps
    layout = Layout(np_, nc)
    sl = layout.slices()
    z = ca.SX.sym("z", config.n_decision)
    p = ca.SX.sym("p", layout.total)
    pose = p[sl["pose"]]
    u_prev = p[sl["last_input"]]
    ref = ca.reshape(p[sl["reference"]], 3, np_)
    u_ref = ca.reshape(p[sl["input_ref"]], 2, nc)
    att = ca.reshape(p[sl["attitude"]], 2, np_)
    k = p[sl["slip_k"]]
    scale = p[sl["speed_scale"]]
    sq_q, sq_r, sq_s = (ca.sqrt(p[sl[n]]) for n in ("q", "r", "s"))
    rho, rho_1 = p[sl["slack"]][0], p[sl["slack"]][1]
    u = ca.reshape(z[: 2 * nc], 2, nc)
    eps = z[2 * nc]

    residuals, poses = [], [pose]
    for i in range(np_):
        u_i = u[:, min(i, nc - 1)]
        pose = slip_map.step(
            pose, u_i, k, config.period_s, att[0, i], att[1, i], config.integrator, scale
        )
        poses.append(pose)
        dx, dy = pose[0] - ref[0, i], pose[1] - ref[1, i]
        if config.error_frame is ErrorFrame.PATH:  # along, across the reference heading
            c, s = ca.cos(ref[2, i]), ca.sin(ref[2, i])
            dx, dy = c * dx + s * dy, c * dy - s * dx
        err = ca.vertcat(dx, dy, wrap_angle(pose[2] - ref[2, i]))
        residuals.append(sq_q * err)
    previous = u_prev
    for i in range(nc):
        residuals.append(sq_r * (u[:, i] - u_ref[:, i]))
        residuals.append(sq_s * (u[:, i] - previous))
        previous = u[:, i]
    residuals.append(ca.sqrt(rho) * eps)
    return z, p, ca.vertcat(*residuals), rho_1 * eps, ca.horzcat(*poses)


def increment_matrix(nc: int) -> np.ndarray:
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


def symbolic_preparation(config: OcpConfig, z_raw: ca.SX, p: ca.SX) -> list[ca.SX]:
    """Project an input guess onto the constraints and form the bounds of Eqs. 21-22.

    Amplitudes are clipped; the slack takes the increment excess, so any guess becomes feasible.
    Returns ``[z, lbx, ubx, lba, uba]``; the first increment is measured from u_{k-1}.
    """
    sl = Layout(config.horizon_steps, config.control_steps).slices()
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
def compiled_functions(config: OcpConfig, slip_map: SlipMap) -> dict:
    """Build (and JIT-compile) the OCP functions once per process and configuration.

    ``iteration(z_raw, p)`` is one Gauss-Newton SQP iteration as a single CasADi graph: project
    the iterate and form the bounds (JIT-compiled SX), linearise the least-squares cost (JIT SX:
    cost, gradient and ``2 J^T J``) and solve the QP for the new iterate.  Through a buffer this
    is one C call per iteration (13 us measured, against ~80 us for the same steps in NumPy).
    ``evaluate(z, p)`` gives the cost and the predicted poses.
    """
    z, p, r, lin, poses = symbolic_problem(config, slip_map)
    jac = ca.jacobian(r, z)
    cost = ca.dot(r, r) + lin
    grad = 2.0 * ca.mtimes(jac.T, r) + ca.gradient(lin, z)
    hess = 2.0 * ca.mtimes(jac.T, jac)
    linearise = compile_function(
        ca.Function("ocp_linearise", [z, p], [cost, grad, hess]), config.jit
    )
    prep = compile_function(
        ca.Function("ocp_prepare", [z, p], symbolic_preparation(config, z, p)), config.jit
    )
    evaluate = compile_function(ca.Function("ocp_evaluate", [z, p], [cost, poses]), config.jit)
    a = increment_matrix(config.control_steps)
    n = config.n_decision
    qp = ca.conic(
        "ocp_qp",
        config.qp_solver.value,
        {"h": ca.Sparsity.dense(n, n), "a": ca.Sparsity.dense(*a.shape)},
        qp_options(config.qp_solver),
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


def qp_options(qp: QpSolver) -> dict:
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
