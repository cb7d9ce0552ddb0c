"""Pure pursuit against the geometry it is built on (Coulter 1992)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from baseline_harness import straight_reference

from trackmpc import VehicleParams
from trackmpc.control.baselines import Lookahead, PurePursuitConfig, PurePursuitController
from trackmpc.control.law import Situation
from trackmpc.reference import Reference


def controller(reference, **params):
    """Fixed lookahead unless the test says otherwise."""
    params.setdefault("lookahead", Lookahead.FIXED)
    return PurePursuitController(VehicleParams(), PurePursuitConfig(**params), reference)


def situation(pose, tau):
    return Situation(
        pose=np.asarray(pose, dtype=float),
        attitude=np.zeros(2),
        tau_s=tau,
        last_u=np.zeros(2),
        slip_k=np.zeros(6),
        dead_reckoning=False,
        deadline_at_s=math.inf,
    )


@pytest.mark.parametrize("radius, lookahead", [(2.0, 0.5), (2.0, 1.5), (5.0, 0.8), (1.0, 0.3)])
def test_on_a_circle_the_curvature_is_the_circles(radius, lookahead):
    """The arc through the vehicle, tangent to its heading, through a point of the circle it
    is on, is that circle: kappa = 1/R for any lookahead < 2R."""
    ref = Reference.from_shape("circle", 0.4, radius_m=radius)
    ctrl = controller(ref, lookahead_m=lookahead)
    tau = 0.5 * ref.duration_s
    r = ref.sample(tau)
    pose = [float(r.x_m), float(r.y_m), float(r.theta_rad)]
    v, omega = ctrl.law.body_command(situation(pose, tau), r)
    assert v > 0.3
    assert omega / v == pytest.approx(1.0 / radius, rel=5e-3)
    # through the shaper: the track speeds keep the curvature
    u = ctrl.law.compute(situation(pose, tau)).u
    b = ctrl.vehicle.track_gauge_m
    assert ((u[1] - u[0]) / b) / (0.5 * (u[0] + u[1])) == pytest.approx(1.0 / radius, rel=5e-3)


@pytest.mark.parametrize("offset, lookahead", [(0.1, 0.5), (-0.3, 0.5), (0.05, 1.2)])
def test_goal_point_on_a_straight_path(offset, lookahead):
    ref = straight_reference()
    law = controller(ref, lookahead_m=lookahead).law
    x0 = 5.0
    pose = np.array([x0, offset, 0.0])
    goal = law.goal_point(pose, x0, lookahead)
    np.testing.assert_allclose(goal, [x0 + math.sqrt(lookahead**2 - offset**2), 0.0], atol=1e-12)
    assert law.curvature(pose, goal) == pytest.approx(-2.0 * offset / lookahead**2, rel=1e-9)


def test_further_than_the_lookahead_it_aims_at_the_point_ahead():
    law = controller(straight_reference(), lookahead_m=0.5).law
    pose = np.array([5.0, 1.0, 0.0])
    goal = law.goal_point(pose, 5.0, 0.5)
    np.testing.assert_allclose(goal, [5.5, 0.0], atol=1e-12)
    assert law.curvature(pose, goal) == pytest.approx(2.0 * -1.0 / (1.0 + 0.25))


def test_beyond_the_end_the_path_continues_straight():
    ref = straight_reference(length_m=30.0)
    law = controller(ref, lookahead_m=0.5).law
    pose = np.array([29.9, 0.1, 0.0])
    goal = law.goal_point(pose, 29.9, 0.5)
    np.testing.assert_allclose(goal, [29.9 + math.sqrt(0.24), 0.0], atol=1e-12)


def test_speed_proportional_lookahead():
    law = controller(
        straight_reference(), lookahead=Lookahead.SPEED, lookahead_m=0.3, lookahead_time_s=1.5
    ).law
    assert law.lookahead_distance(0.4) == pytest.approx(0.6)
    assert law.lookahead_distance(0.1) == pytest.approx(0.3)
    fixed = controller(straight_reference(), lookahead_m=0.3).law
    assert fixed.lookahead_distance(0.4) == pytest.approx(0.3)


@pytest.mark.parametrize(
    "lag, expected", [(0.2, 0.4 + 0.6 * 0.2), (0.0, 0.4), (-1.0, 0.0), (1.0, 0.6)]
)
def test_along_track_speed_loop(lag, expected):
    ref = straight_reference()
    law = controller(ref, k_along_per_s=0.6).law
    tau = 10.0
    r = ref.sample(tau)
    pose = [float(r.x_m) - lag, 0.0, 0.0]
    v, _ = law.body_command(situation(pose, tau), r)
    assert v == pytest.approx(expected)
