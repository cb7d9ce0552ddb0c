import math

import numpy as np
import pytest

from trackmpc.model.limits import (
    DynamicsLimitParams,
    InputLimits,
    derive_limits,
    enforce,
    steady_turn_forces,
)
from trackmpc.model.vehicle import VehicleParams

G = 9.81


def test_straight_running_needs_only_rolling_resistance():
    v = VehicleParams()
    f = steady_turn_forces(v, 0.4, math.inf)
    assert f.f_xl_n == pytest.approx(0.06 * 220 * G / 2) and f.f_xr_n == f.f_xl_n


def test_turn_moment_balance_and_outer_track_drives():
    v = VehicleParams()
    f = steady_turn_forces(v, 0.3, 2.0)  # left turn: right track is outer
    assert f.f_xr_n > f.f_xl_n
    # Yaw moment balance about the CoG (Eq. 1, steady state): (B/2)(F_xr - F_xl) = M_r - F_Gy s0
    assert 0.5 * v.track_gauge_m * (f.f_xr_n - f.f_xl_n) == pytest.approx(
        f.turning_moment_nm - f.f_gy_n * f.s0_m, rel=1e-9
    )
    # Nikitin's turning-resistance coefficient (Wong)
    assert f.turn_resistance_coefficient == pytest.approx(0.6 / (0.925 + 0.15 * 2.0 / 0.68))
    mirrored = steady_turn_forces(v, 0.3, -2.0)
    assert mirrored.f_xl_n == pytest.approx(f.f_xr_n) and mirrored.f_xr_n == pytest.approx(f.f_xl_n)


def test_eq24_is_the_power_speed_relation_in_si_units():
    v = VehicleParams()
    d = derive_limits(v, 0.4, 2.0)
    t_x = max(abs(t) for t in d.torque_demand_nm)
    # 9550 is 30000/pi rounded, so the two agree to 1e-4.
    assert d.power_speed_bound_mps == pytest.approx(
        v.max_power_w * v.sprocket_radius_m / t_x, rel=1e-4
    )


def test_table_1_derivation_next_to_table_2():
    """What Table 1 yields next to Table 2's +-0.6 m/s and 0.1 m/s per 100 ms (k_p = 1).

    Straight, 0 kg: the power bound (Eq. 24) is ~25 m/s and the adhesion bound (Eq. 25,
    phi = 0.55) 4.8 m/s^2; the rated torque limits the acceleration to ~4.2 m/s^2, i.e. 0.42 m/s
    per 100 ms.  Table 2's limits are 4x (increment) and >5x (speed) more conservative than the
    motor and adhesion allow: the paper must use a large protection coefficient or another
    criterion (ride comfort, GNSS/heading quality) that it does not state.
    """
    v = VehicleParams()
    d = derive_limits(v, 0.4, math.inf)
    assert d.power_speed_bound_mps == pytest.approx(24.7, abs=0.1)
    assert d.adhesion_accel_mps2 == pytest.approx(0.55 * G - 0.06 * G, rel=1e-9)
    assert d.limits.max_increment_mps == pytest.approx(0.416, abs=1e-3)
    table2 = InputLimits()
    assert d.limits.max_speed_mps > table2.max_speed_mps
    assert d.limits.max_increment_mps > table2.max_increment_mps
    # Heavy payload in a tight turn: the torque demand of the outer track exceeds the rating.
    heavy = derive_limits(v.with_payload(100.0), 0.4, 1.0)
    assert not heavy.torque_feasible and max(heavy.torque_demand_nm) > 60.0
    # A protection coefficient scales both bounds down.
    kp = derive_limits(v, 0.4, 2.0, DynamicsLimitParams(protection_coefficient=4.0))
    assert kp.power_speed_bound_mps == pytest.approx(
        derive_limits(v, 0.4, 2.0).power_speed_bound_mps / 4
    )


def test_invalid_arguments():
    with pytest.raises(ValueError, match="radius_m"):
        steady_turn_forces(VehicleParams(), 0.4, 0.0)
    with pytest.raises(ValueError, match="protection_coefficient"):
        DynamicsLimitParams(protection_coefficient=0.5)
    with pytest.raises(ValueError, match="max_speed_mps"):
        InputLimits(max_speed_mps=-1.0)


# -- the one-command fast path of enforce: the array formula is the oracle ------------------
def _enforce_arrays(u, last, limits):
    """enforce's rule written with NumPy arrays (the general path, restated here)."""
    u = np.where(np.isfinite(u), u, last)
    v, dv = limits.max_speed_mps, limits.max_increment_mps
    return np.clip(np.clip(u, last - dv, last + dv), -v, v)


def test_enforce_on_one_command_is_bit_for_bit_the_array_rule():
    rng = np.random.default_rng(7)
    limits = InputLimits()
    specials = [0.0, -0.0, 0.6, -0.6, 0.5, -0.5, 0.7, math.nan, math.inf, -math.inf]
    cases = [(rng.normal(0.0, 0.5, 2), rng.uniform(-0.6, 0.6, 2)) for _ in range(3000)]
    cases += [
        (np.array([a, b]), np.array([c, d]))
        for a in specials
        for b in specials[:3]
        for c in (0.0, -0.0, 0.6, -0.55)
        for d in (0.1, -0.0)
    ]
    for u, last in cases:
        got = enforce(u, last, limits)
        want = _enforce_arrays(u, last, limits)
        assert got.shape == (2,) and got.dtype == np.float64
        assert np.array_equal(got, want) and np.array_equal(np.signbit(got), np.signbit(want))


def test_enforce_keeps_the_array_rule_for_a_non_finite_last_command_and_for_many():
    limits = InputLimits()
    u, last = np.array([0.3, 0.2]), np.array([math.nan, 0.1])
    assert np.array_equal(
        enforce(u, last, limits), _enforce_arrays(u, last, limits), equal_nan=True
    )
    many = np.random.default_rng(8).normal(0.0, 0.5, (50, 2))
    prev = np.zeros((50, 2))
    assert np.array_equal(enforce(many, prev, limits), _enforce_arrays(many, prev, limits))
