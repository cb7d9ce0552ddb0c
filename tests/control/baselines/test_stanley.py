"""Stanley's law as a yaw-rate command: its closed loop against the linearised oracle."""

from __future__ import annotations

import math

import numpy as np
import pytest
from baseline_harness import IMMEDIATE, run_ideal, sampled_lateral_loop, straight_reference

from trackmpc import VehicleParams
from trackmpc.control.baselines import StanleyConfig, StanleyController
from trackmpc.control.law import Situation
from trackmpc.reference import Reference

V = 0.4


@pytest.mark.parametrize(
    "k_heading, k_cross, v_soft", [(2.0, 1.0, 0.05), (3.0, 0.5, 0.2), (1.0, 2.0, 0.05)]
)
def test_lateral_offset_decays_as_the_linearised_loop_predicts(k_heading, k_cross, v_soft):
    """Linearised on a straight path: omega = -k_h psi - k_h k_c d / (v + v_soft)."""
    ref = straight_reference(V)
    cfg = StanleyConfig(
        screen=IMMEDIATE,
        k_heading_per_s=k_heading,
        k_cross_per_s=k_cross,
        softening_speed_mps=v_soft,
    )
    ctrl = StanleyController(VehicleParams(), cfg, ref)
    d0, steps = 0.02, 150  # small: the increment limit does not act
    poses, _ = run_ideal(ctrl, steps, [0.0, d0, 0.0], start_u=(V, V))
    gain_d = k_heading * k_cross / (V + v_soft)
    oracle = sampled_lateral_loop(V, gain_d, k_heading, d0, steps)
    assert np.max(np.abs(poses[:, 1] - oracle)) < 0.01 * d0
    assert abs(poses[-1, 1]) < 0.05 * d0  # it converges
    # the oracle can tell a wrong gain apart: 30 % off is far outside the tolerance
    wrong = sampled_lateral_loop(V, 1.3 * gain_d, k_heading, d0, steps)
    assert np.max(np.abs(wrong - oracle)) > 0.1 * d0


def test_on_the_path_it_commands_the_curvature_feedforward():
    ref = Reference.from_shape("circle", 0.4, radius_m=2.0)
    ctrl = StanleyController(VehicleParams(), reference=ref)
    tau = 0.5 * ref.duration_s
    r = ref.sample(tau)
    pose = np.array([float(r.x_m), float(r.y_m), float(r.theta_rad)])
    sit = Situation(
        pose=pose,
        attitude=np.zeros(2),
        tau_s=tau,
        last_u=np.zeros(2),
        slip_k=np.zeros(6),
        dead_reckoning=False,
        deadline_at_s=math.inf,
    )
    v, omega = ctrl.law.body_command(sit, r)
    assert omega == pytest.approx(v / 2.0, rel=2e-3)


def test_heading_error_alone_turns_towards_the_path_heading():
    ref = straight_reference(V)
    ctrl = StanleyController(
        VehicleParams(), StanleyConfig(k_heading_per_s=2.0, screen=IMMEDIATE), ref
    )
    r = ref.sample(5.0)
    sit = Situation(
        pose=np.array([float(r.x_m), 0.0, 0.1]),
        attitude=np.zeros(2),
        tau_s=5.0,
        last_u=np.zeros(2),
        slip_k=np.zeros(6),
        dead_reckoning=False,
        deadline_at_s=math.inf,
    )
    _, omega = ctrl.law.body_command(sit, r)
    assert omega == pytest.approx(-0.2, rel=1e-9)
