import numpy as np
import pytest

from trackmpc.control.nmpc.config import ErrorFrame, OcpConfig, SolverKind
from trackmpc.control.nmpc.ocp import OcpParameters, TrackingOcp
from trackmpc.model.limits import InputLimits

NP, NC = 12, 3


def random_problem(rng):
    """A state near a curved reference, a last command, terrain attitude and an ICR geometry."""
    t = np.arange(1, NP + 1) * 0.1
    v, kappa = rng.uniform(0.2, 0.5), rng.uniform(-0.8, 0.8)
    th = kappa * v * t
    ref = np.stack([np.cumsum(v * np.cos(th) * 0.1), np.cumsum(v * np.sin(th) * 0.1), th], 1)
    params = OcpParameters(
        pose=rng.normal(0.0, [0.1, 0.1, 0.1]),
        last_input=rng.uniform(0.0, 0.6, 2),
        reference_poses=ref,
        input_reference=np.full((NC, 2), v) * rng.integers(0, 2),
        attitude=rng.normal(0.0, 0.05, (NP, 2)),
        slip_k=rng.normal(0.0, 0.03, 6),
    )
    return params, np.full((NC, 2), v)


@pytest.fixture(scope="module")
def ocp():
    # The real-time solver with a generous iteration cap: Gauss-Newton converges linearly.
    return TrackingOcp(OcpConfig(max_iterations=200))


def test_real_time_solver_and_ipopt_reach_the_same_optimum(ocp):
    rng = np.random.default_rng(42)
    for _ in range(40):
        params, guess = random_problem(rng)
        rt = ocp.solve(params, guess, solver=SolverKind.GAUSS_NEWTON)
        ref = ocp.solve(params, guess, solver=SolverKind.IPOPT)
        assert rt.success and ref.success
        assert rt.cost == pytest.approx(ref.cost, rel=1e-6)
        np.testing.assert_allclose(rt.inputs[0], ref.inputs[0], atol=1e-5)


def test_casadi_sqpmethod_agrees_too(ocp):
    rng = np.random.default_rng(7)
    for _ in range(10):
        params, guess = random_problem(rng)
        rt = ocp.solve(params, guess)
        sqp = ocp.solve(params, guess, solver=SolverKind.SQP)
        assert sqp.cost == pytest.approx(rt.cost, rel=1e-6)


@pytest.mark.parametrize(
    ("speed_scale", "q_weights", "frame"),
    [
        (1.0, None, ErrorFrame.WORLD),
        (0.95, None, ErrorFrame.WORLD),
        (1.0, (20.0, 5.0, 80.0), ErrorFrame.WORLD),
        (1.0, (20.0, 5.0, 80.0), ErrorFrame.PATH),
    ],
)
def test_cost_matches_an_independent_numpy_evaluation(ocp, speed_scale, q_weights, frame):
    """... also with this step's own diag(Q) (scheduled weights) instead of the config's, and
    with the position error along / across the reference heading (``error_frame = path``)."""
    from dataclasses import replace

    from trackmpc.model.kinematics import body_velocity

    if frame is ErrorFrame.PATH:
        ocp = TrackingOcp(OcpConfig(max_iterations=200, error_frame=frame))
    rng = np.random.default_rng(3)
    params, guess = random_problem(rng)
    params = replace(params, speed_scale=speed_scale, q_weights=q_weights)
    sol = ocp.solve(params, guess)
    q = ocp.config.q_weights if q_weights is None else q_weights
    # Re-evaluate Eq. 11 by hand with the Euler model (Eq. 13) and the slip map of Eq. 5, the
    # ground moving at s times the planned track speeds.
    c = ocp.config
    pose, cost, prev = params.pose.copy(), 0.0, params.last_input
    for i in range(NP):
        u = speed_scale * sol.inputs[min(i, NC - 1)]
        icr = ocp.slip_map.icr(params.slip_k, u[0], u[1])
        v_x, v_y, om = body_velocity(u[0], u[1], icr)
        b, g = params.attitude[i]
        th = pose[2]
        xd = (
            np.cos(th) * np.cos(b) * v_x
            + (np.cos(th) * np.sin(b) * np.sin(g) - np.sin(th) * np.cos(g)) * v_y
        )
        yd = (
            np.sin(th) * np.cos(b) * v_x
            + (np.sin(th) * np.sin(b) * np.sin(g) + np.cos(th) * np.cos(g)) * v_y
        )
        pose = pose + 0.1 * np.array([xd, yd, om])
        e = pose - params.reference_poses[i]
        e[2] = np.arctan2(np.sin(e[2]), np.cos(e[2]))
        if frame is ErrorFrame.PATH:
            th_r = params.reference_poses[i][2]
            along = np.cos(th_r) * e[0] + np.sin(th_r) * e[1]
            e[:2] = along, -np.sin(th_r) * e[0] + np.cos(th_r) * e[1]
        cost += np.dot(q, e**2)
    for i in range(NC):
        cost += np.dot(c.r_weights, (sol.inputs[i] - params.input_reference[i]) ** 2)
        cost += np.dot(c.s_weights, (sol.inputs[i] - prev) ** 2)
        prev = sol.inputs[i]
    cost += c.slack_weight * sol.slack**2 + c.slack_linear_weight * sol.slack
    assert sol.cost == pytest.approx(cost, rel=1e-12)
    np.testing.assert_allclose(sol.predicted_poses[-1], pose, atol=1e-12)


def test_slack_is_zero_when_feasible_and_positive_only_when_forced(ocp):
    rng = np.random.default_rng(11)
    for _ in range(20):
        params, guess = random_problem(rng)
        assert ocp.solve(params, guess).slack <= 1e-12  # zero to the QP solver's precision
    # Forced: the last command lies 0.3 m/s outside the amplitude limit (e.g. after the limits
    # were tightened): |u0| <= 0.6 and |u0 - 0.9| <= 0.1 cannot both hold, so eps = 0.2.
    params, guess = random_problem(rng)
    forced = OcpParameters(
        pose=params.pose,
        last_input=np.array([0.9, 0.5]),
        reference_poses=params.reference_poses,
        input_reference=params.input_reference,
        attitude=params.attitude,
        slip_k=params.slip_k,
    )
    sol = ocp.solve(forced, guess)
    ipopt = ocp.solve(forced, guess, solver=SolverKind.IPOPT)
    assert sol.slack == pytest.approx(0.2, abs=1e-9)
    assert ipopt.slack == pytest.approx(0.2, abs=1e-6)
    assert np.all(np.abs(sol.inputs) <= 0.6 + 1e-12)


def test_constraints_hold_in_every_solution(ocp):
    rng = np.random.default_rng(5)
    lim = InputLimits()
    for _ in range(30):
        params, guess = random_problem(rng)
        sol = ocp.solve(params, guess)
        u = np.vstack([params.last_input, sol.inputs])
        assert np.all(np.abs(sol.inputs) <= lim.max_speed_mps + 1e-12)
        assert np.all(np.abs(np.diff(u, axis=0)) <= lim.max_increment_mps + sol.slack + 1e-9)


def test_rti_does_one_iteration_and_improves_the_cost(ocp):
    rng = np.random.default_rng(9)
    params, guess = random_problem(rng)
    start_cost, _ = ocp.evaluate(ocp.feasible_start(guess, params), params)
    rti = ocp.solve(params, guess, solver=SolverKind.RTI)
    assert rti.iterations == 1 and rti.cost <= start_cost


def test_config_errors_name_the_field():
    with pytest.raises(ValueError, match="control_steps"):
        OcpConfig(control_steps=20)
    with pytest.raises(ValueError, match="q_weights"):
        OcpConfig(q_weights=(1.0, 2.0))
    with pytest.raises(ValueError, match="qp_solver"):
        OcpConfig(qp_solver="gurobi")


def test_compiled_and_virtual_machine_functions_agree():
    """JIT is an optimisation only: without a compiler the same problem gives the same answer."""
    from trackmpc.fastfn import JitMode

    rng = np.random.default_rng(21)
    vm = TrackingOcp(OcpConfig(jit=JitMode.OFF))
    jit = TrackingOcp(OcpConfig(jit=JitMode.ON))
    for _ in range(5):
        params, guess = random_problem(rng)
        a, b = vm.solve(params, guess), jit.solve(params, guess)
        np.testing.assert_allclose(a.z, b.z, atol=1e-12)
        assert a.cost == pytest.approx(b.cost, rel=1e-12)


def test_the_ocp_bounds_and_the_violation_rule_define_the_same_feasible_set(ocp):
    """One source of the limits: a plan satisfies the OCP's Eq. 21-22 rows with zero slack exactly
    when trackmpc.model.limits.command_violations finds nothing wrong with it."""
    from trackmpc.model.limits import command_violations

    rng = np.random.default_rng(3)
    lim = InputLimits()
    agreed = {True: 0, False: 0}
    for _ in range(300):
        params, _ = random_problem(rng)
        plan = params.last_input + np.cumsum(rng.normal(0.0, 0.08, (3, 2)), axis=0)
        plan = np.clip(plan, -0.65, 0.65)
        z = np.append(plan.ravel(), 0.0)
        _, lbx, ubx, lba, uba = ocp.prepare(plan, params)
        rows = ocp.increment_rows @ z
        in_ocp = bool(
            np.all(z >= lbx - 1e-9)
            and np.all(z <= ubx + 1e-9)
            and np.all(rows >= lba - 1e-9)
            and np.all(rows <= uba + 1e-9)
        )
        ok = not np.any(command_violations(plan, lim, initial=params.last_input))
        assert in_ocp == ok
        agreed[ok] += 1
    assert agreed[True] > 30 and agreed[False] > 30  # both sides of the boundary were tested
