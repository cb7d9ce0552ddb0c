"""MPPI: its rollout against a second integrator, its limits, its reduction to the nominal,
its sample efficiency and its determinism."""

from __future__ import annotations

import math

import numpy as np
import pytest
from baseline_harness import IMMEDIATE, TickClock, straight_reference

from trackmpc import Status, VehicleParams
from trackmpc.control.baselines import MppiConfig, MppiController
from trackmpc.control.law import Situation
from trackmpc.model.kinematics import ICR, Integrator, discrete_step
from trackmpc.model.limits import InputLimits, command_violations
from trackmpc.reference import Reference


def law(reference=None, **params):
    ref = reference if reference is not None else Reference.from_shape("circle", 0.4, radius_m=2.0)
    return MppiController(VehicleParams(), MppiConfig(**params), ref).law


def situation(law_, tau, offset=(0.0, 0.0, 0.0), last_u=None, plan=None, slip_k=None):
    r = law_.reference.sample(tau)
    pose = np.array([float(r.x_m), float(r.y_m), float(r.theta_rad)]) + np.asarray(offset)
    if last_u is None:
        v = float(r.speed_mps)
        last_u = np.array([v, v])
    return Situation(
        pose=pose,
        attitude=np.array([0.03, -0.05]),
        tau_s=tau,
        last_u=np.asarray(last_u, dtype=float),
        slip_k=np.zeros(6) if slip_k is None else np.asarray(slip_k),
        dead_reckoning=False,
        deadline_at_s=math.inf,
        shifted_plan=plan,
    )


@pytest.mark.parametrize("slip_k", [None, [0.05, 0.02, -0.04, 0.01, 0.1, 0.02]])
def test_rollout_equals_step_by_step_integration(slip_k):
    m = law()
    sit = situation(m, 10.0, offset=(0.1, -0.05, 0.2), slip_k=slip_k)
    rng = np.random.default_rng(3)
    u = rng.uniform(-0.6, 0.6, (2, m.config.horizon_steps, 4))
    x, y, th = m.rollout(sit.pose, u, sit.slip_k, sit.attitude)
    for k in range(u.shape[2]):
        pose = sit.pose.copy()
        for i in range(u.shape[1]):
            ui = u[:, i, k]
            icr = (
                ICR.ideal(0.68)
                if slip_k is None
                else m.shaper.slip_map.icr(np.asarray(slip_k), ui[0], ui[1])
            )
            pose = discrete_step(
                pose, ui, icr, 0.1, float(sit.attitude[0]), float(sit.attitude[1]), Integrator.EULER
            )
            np.testing.assert_allclose([x[i, k], y[i, k], th[i, k]], pose, rtol=0, atol=1e-6)


def test_every_sampled_sequence_is_inside_the_limits():
    m = law(
        yaw_rate_noise_radps=2.0,
        speed_noise_mps=0.5,  # large noise: the limits must act
        constraint_weight=1.0,
    )
    sit = situation(m, 10.0, last_u=[0.55, -0.2])
    u, raw = m.sample(sit, m.nominal(sit, m.reference.horizon(10.0, 20, 0.1)))
    assert np.abs(u - raw).max() > 0.1
    for k in range(u.shape[2]):
        assert not command_violations(u[:, :, k].T, m.limits, sit.last_u).any()


def test_samples_respect_the_turning_radius_before_the_increment_limit():
    ref = Reference.from_shape("circle", 0.4, radius_m=2.0)
    ctrl = MppiController(
        VehicleParams(),
        MppiConfig(min_turn_radius_m=3.0, yaw_rate_noise_radps=1.0),
        ref,
        limits=InputLimits(max_increment_mps=10.0),
    )
    m = ctrl.law
    sit = situation(m, 10.0)
    u, _ = m.sample(sit, m.nominal(sit, m.reference.horizon(10.0, 20, 0.1)))
    v, omega = 0.5 * (u[0] + u[1]), (u[1] - u[0]) / 0.68
    assert np.all(np.abs(omega) <= np.abs(v) / 3.0 + 1e-12)
    assert np.mean(np.abs(omega) >= np.abs(v) / 3.0 - 1e-12) > 0.2  # the limit acts


def test_with_zero_noise_mppi_returns_its_nominal():
    m = law(speed_noise_mps=0.0, yaw_rate_noise_radps=0.0, samples=50)
    tau = 10.0
    ref = m.reference.horizon(tau, 20, 0.1)
    sit0 = situation(m, tau)
    nominal = m.nominal(sit0, ref)  # the feed-forward: feasible, smooth
    sit = situation(m, tau, last_u=nominal[0], plan=nominal)
    result = m.optimise(sit)
    np.testing.assert_allclose(result.plan, nominal, atol=1e-12)
    assert result.effective_samples == pytest.approx(50.0)


def test_cost_falls_with_more_samples():
    costs = {}
    for samples in (4, 64, 1024):
        runs = []
        for seed in range(6):
            m = law(samples=samples, seed=seed)
            sit = situation(m, 10.0, offset=(0.0, 0.15, -0.2))  # something to correct
            runs.append(m.optimise(sit).cost)
        costs[samples] = float(np.mean(runs))
    assert costs[1024] < costs[64] < costs[4]


def test_same_seed_same_plan_and_reset_reseeds():
    m = law(seed=7)
    sit = situation(m, 10.0, offset=(0.0, 0.1, 0.0))
    first = m.optimise(sit).plan
    second = m.optimise(sit).plan
    assert not np.array_equal(first, second)  # the generator moved on
    m.reset()
    np.testing.assert_array_equal(m.optimise(sit).plan, first)
    np.testing.assert_array_equal(law(seed=7).optimise(sit).plan, first)
    assert not np.array_equal(law(seed=8).optimise(sit).plan, first)


def test_the_plan_is_the_supervisors_fallback():
    ref = straight_reference()
    ctrl = MppiController(
        VehicleParams(), MppiConfig(samples=100, screen=IMMEDIATE), ref, clock=TickClock()
    )
    from trackmpc import Measurement

    def measure(k):
        return Measurement(t_s=0.1 * k, x_m=0.04 * k, y_m=0.0, theta_rad=0.0)

    first = ctrl.step(measure(0))
    assert first.status is Status.OK and first.planned_inputs.shape == (20, 2)
    ctrl.law.optimise = lambda situation: (_ for _ in ()).throw(RuntimeError("injected"))
    second = ctrl.step(measure(1))
    assert second.status is Status.SOLVER_FAILED_PLAN
    assert "law_exception" in second.faults
    np.testing.assert_allclose(second.u, first.planned_inputs[1], atol=1e-12)
