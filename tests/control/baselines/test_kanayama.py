"""Kanayama's tracking law: its error dynamics against the closed forms of Kanayama et al."""

from __future__ import annotations

import math

import numpy as np
import pytest
from baseline_harness import IMMEDIATE, run_ideal, sampled_lateral_loop, straight_reference

from trackmpc import VehicleParams
from trackmpc.control.baselines import KanayamaConfig, KanayamaController
from trackmpc.control.law import Situation
from trackmpc.reference import Reference

V = 0.4


@pytest.mark.parametrize("k_y, k_theta", [(10.0, 4.0), (4.0, 2.0 * math.sqrt(4.0)), (25.0, 3.0)])
def test_lateral_error_decays_at_the_rate_its_gains_predict(k_y, k_theta):
    """Linearised: e_y'' + v_r k_theta e_y' + v_r^2 k_y e_y = 0, i.e. omega = -v_r k_y d -
    v_r k_theta psi for an offset d left of a straight path (here sampled at 10 Hz)."""
    ref = straight_reference(V)
    ctrl = KanayamaController(
        VehicleParams(),
        KanayamaConfig(k_y_per_m2=k_y, k_theta_per_m=k_theta, screen=IMMEDIATE),
        ref,
    )
    d0, steps = 0.02, 150  # small: the increment limit does not act
    poses, _ = run_ideal(ctrl, steps, [0.0, d0, 0.0], start_u=(V, V))
    oracle = sampled_lateral_loop(V, V * k_y, V * k_theta, d0, steps)
    assert np.max(np.abs(poses[:, 1] - oracle)) < 0.01 * d0
    assert abs(poses[-1, 1]) < 0.05 * d0
    wrong = sampled_lateral_loop(V, 1.3 * V * k_y, V * k_theta, d0, steps)
    assert np.max(np.abs(wrong - oracle)) > 0.1 * d0


def test_continuous_decay_rate_of_the_critically_damped_gains():
    """k_theta = 2 sqrt(k_y): both poles at -v_r sqrt(k_y); the sampled loop approaches it."""
    k_y = 4.0
    rate = V * math.sqrt(k_y)
    t = np.arange(0, 151) * 0.1
    continuous = 0.05 * (1.0 + rate * t) * np.exp(-rate * t)
    sampled = sampled_lateral_loop(V, V * k_y, V * 2.0 * math.sqrt(k_y), 0.05, 150)
    assert np.max(np.abs(sampled - continuous)) < 0.05 * 0.05


@pytest.mark.parametrize("k_x", [0.5, 1.0, 2.0])
def test_along_track_error_decays_geometrically(k_x):
    """e_x' = -k_x e_x on a straight line; sampled at T: e_x,k = e_x,0 (1 - k_x T)^k."""
    ref = straight_reference(V)
    ctrl = KanayamaController(VehicleParams(), KanayamaConfig(k_x_per_s=k_x, screen=IMMEDIATE), ref)
    e0, steps = 0.1, 40
    poses, _ = run_ideal(ctrl, steps, [-e0, 0.0, 0.0], start_u=(V + k_x * e0,) * 2)
    t = np.arange(steps + 1) * 0.1
    e_x = V * t - poses[:, 0]
    np.testing.assert_allclose(e_x, e0 * (1.0 - k_x * 0.1) ** np.arange(steps + 1), atol=1e-9)


def test_on_the_reference_it_commands_the_feedforward():
    ref = Reference.from_shape("circle", 0.4, radius_m=2.0)
    ctrl = KanayamaController(VehicleParams(), reference=ref)
    tau = 0.5 * ref.duration_s
    r = ref.sample(tau)
    sit = Situation(
        pose=np.array([float(r.x_m), float(r.y_m), float(r.theta_rad)]),
        attitude=np.zeros(2),
        tau_s=tau,
        last_u=np.zeros(2),
        slip_k=np.zeros(6),
        dead_reckoning=False,
        deadline_at_s=math.inf,
    )
    v, omega = ctrl.law.body_command(sit, r)
    assert v == pytest.approx(float(r.speed_mps), abs=1e-12)
    assert omega == pytest.approx(float(r.speed_mps * r.curvature_per_m), abs=1e-12)
