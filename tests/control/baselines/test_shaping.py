"""The one body-command -> track-speed mapping of the baselines
(trackmpc.control.supervisor.shaping)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from trackmpc.control.supervisor.shaping import TrackShaper, min_turn_radius_m
from trackmpc.errors import InvalidParameterError
from trackmpc.model.feedforward import feedforward_speeds
from trackmpc.model.kinematics import body_velocity
from trackmpc.model.limits import derive_limits
from trackmpc.model.slip_map import SlipMap
from trackmpc.model.vehicle import VehicleParams

B = 0.68


def shaper(**kw):
    args = {
        "track_gauge_m": B,
        "max_speed_mps": 0.6,
        "min_turn_radius_m": 0.34,
        "turn_speed_floor_mps": 0.0,
        "slip_map": SlipMap(track_gauge_m=B),
    }
    args.update(kw)
    return TrackShaper(**args)


def curvature_of(u):
    """Path curvature omega / v of ideal track speeds (Eq. 3 with the ideal ICR)."""
    v = 0.5 * (u[..., 0] + u[..., 1])
    omega = (u[..., 1] - u[..., 0]) / B
    return omega / v


def test_ideal_inversion_is_the_papers_feedforward():
    rng = np.random.default_rng(1)
    v = rng.uniform(0.0, 0.3, 50)
    kappa = rng.uniform(-0.5, 0.5, 50)  # radii >= 2 m: the radius limit does not act
    u = shaper().track_speeds(v, v * kappa)
    np.testing.assert_allclose(u, feedforward_speeds(v, kappa, B), rtol=0, atol=1e-15)


def test_amplitude_scaling_keeps_the_curvature():
    s = shaper()
    for v, radius in [(1.0, 1.5), (0.9, -0.8), (2.0, 0.5), (0.7, 50.0)]:
        u = s.track_speeds(v, v / radius)
        assert max(abs(u[0]), abs(u[1])) == pytest.approx(0.6, abs=1e-12)
        assert curvature_of(u) == pytest.approx(1.0 / radius, rel=1e-12)
    # clipping each track alone would have straightened the turn: the oracle is not vacuous
    clipped = np.clip(feedforward_speeds(1.0, 1 / 1.5, B), -0.6, 0.6)
    assert abs(curvature_of(clipped) - 1 / 1.5) > 0.1


def test_below_the_limit_nothing_is_scaled():
    u = shaper().track_speeds(0.3, 0.2)
    np.testing.assert_allclose(u, [0.3 - 0.34 * 0.2, 0.3 + 0.34 * 0.2], atol=1e-15)


@pytest.mark.parametrize(
    "v, omega, floor, expected",
    [
        (0.3, 5.0, 0.0, 0.3 / 0.5),  # a turn tighter than R_min: limited to v / R_min
        (0.3, -5.0, 0.0, -0.3 / 0.5),
        (0.0, 1.0, 0.0, 0.0),  # no turning on the spot without a floor
        (0.0, 1.0, 0.05, 0.05 / 0.5),  # a slow pivot with one
        (0.3, 0.2, 0.0, 0.2),  # inside the limit: unchanged
    ],
)
def test_turning_radius_limit(v, omega, floor, expected):
    s = shaper(min_turn_radius_m=0.5, turn_speed_floor_mps=floor)
    u = s.track_speeds(v, omega)
    _, _, omega_out = body_velocity(u[0], u[1], s.ideal_icr)
    assert omega_out == pytest.approx(expected, abs=1e-12)


def test_default_radius_keeps_the_inner_track_from_reversing():
    s = shaper()
    for v, omega in [(0.4, 3.0), (0.2, -10.0), (0.05, 0.5)]:
        u = s.track_speeds(v, omega)
        assert np.all(u >= -1e-15)
        assert min(abs(u[0]), abs(u[1])) == pytest.approx(0.0, abs=1e-12)


def test_slip_corrected_inversion_gives_the_asked_body_motion():
    s = shaper()
    k = np.array([0.05, 0.03, -0.04, 0.02, 0.05, 0.03])
    for v, omega in [(0.3, 0.2), (0.4, -0.5), (0.25, 0.6)]:
        u = s.track_speeds(v, omega, k)
        v_x, _, w = body_velocity(u[0], u[1], s.slip_map.icr(k, u[0], u[1]))
        assert v_x == pytest.approx(v, abs=2e-4)
        assert w == pytest.approx(omega, abs=2e-4)
        assert not np.allclose(u, s.track_speeds(v, omega))  # the slip map does matter


def test_element_wise_on_arrays():
    s = shaper()
    rng = np.random.default_rng(2)
    v = rng.uniform(-0.2, 1.2, (7, 5))
    omega = rng.uniform(-3, 3, (7, 5))
    u = s.track_speeds(v, omega)
    assert u.shape == (7, 5, 2)
    for i in range(7):
        for j in range(5):
            np.testing.assert_array_equal(u[i, j], s.track_speeds(v[i, j], omega[i, j]))


def test_non_finite_commands_give_zero():
    u = shaper().track_speeds(
        np.array([np.nan, 0.3, np.inf, 1e308]), np.array([0.1, np.nan, 0.0, 1e308])
    )
    assert np.all(np.isfinite(u))
    np.testing.assert_array_equal(u[:3], 0.0)


def test_min_turn_radius_of_the_nominal_vehicle_is_half_the_gauge():
    assert min_turn_radius_m(VehicleParams(), 0.6) == pytest.approx(B / 2)


def test_min_turn_radius_of_a_loaded_vehicle_is_the_first_feasible_one():
    loaded = VehicleParams().with_payload(100.0)
    radius = min_turn_radius_m(loaded, 0.6)
    # independent oracle: a scan of the torque feasibility of Eqs. 2 and 23
    grid = np.arange(0.34, 6.0, 0.01)
    feasible = [derive_limits(loaded, 0.6, r).torque_feasible for r in grid]
    first = grid[int(np.argmax(feasible))]
    assert radius == pytest.approx(first, abs=0.011)
    assert 1.0 < radius < 4.0


def test_for_vehicle_derives_or_takes_the_radius():
    v = VehicleParams()
    assert TrackShaper.for_vehicle(v, 0.6, None, 0.0).min_turn_radius_m == pytest.approx(0.34)
    assert TrackShaper.for_vehicle(v, 0.6, 1.2, 0.0).min_turn_radius_m == 1.2
    with pytest.raises(InvalidParameterError, match="min_turn_radius_m"):
        TrackShaper.for_vehicle(v, 0.6, math.nan, 0.0)
