"""The compiled slip-aware horizon numerics against the NumPy path they replace, bit for bit."""

import numpy as np
import pytest

from trackmpc.control.nmpc.slip_horizon import SlipHorizon
from trackmpc.model.feedforward import feedforward_speeds
from trackmpc.model.kinematics import ICR, body_velocity
from trackmpc.model.slip_map import SlipMap

B, NP, NC = 0.68, 19, 3


def _numpy_path(slip_map, speed, kappa, k, vmax):
    """What NmpcLaw computes without the fast path (feedforward, input_reference, crab_angle)."""
    ff = feedforward_speeds(speed, kappa, B, vmax)
    icr = slip_map.icr(k, ff[:, 0], ff[:, 1])
    head = ICR.trusted(icr.y_l[:NC], icr.y_r[:NC], icr.x_c[:NC])
    u_ref = feedforward_speeds(speed[:NC], kappa[:NC], B, vmax, head)
    tail = ICR.trusted(icr.y_l[1:], icr.y_r[1:], icr.x_c[1:])
    v_x, v_y, _ = body_velocity(ff[1:, 0], ff[1:, 1], tail)
    crab = np.where(np.abs(v_x) > 1e-3, np.arctan2(v_y, np.abs(v_x)), 0.0)
    return ff, u_ref, crab


def _same_bits(a, b):
    return np.array_equal(a, b) and np.array_equal(np.signbit(a), np.signbit(b))


@pytest.mark.parametrize("vmax", [0.6, np.inf])
@pytest.mark.parametrize(
    "slip_map",
    [SlipMap(), SlipMap(max_yaw_rate_gain=5.0)],
    ids=["spread-bound-binds", "spread-bound-slack"],
)
def test_the_compiled_horizon_is_the_numpy_path_bit_for_bit(slip_map, vmax):
    # both branches of the projection: the yaw-rate gain bound widens the spread, or not
    assert (slip_map.min_spread_m > 2.0 * slip_map.y_min_m) == (slip_map == SlipMap())
    horizon = SlipHorizon(slip_map, B, vmax, NP, NC)
    rng = np.random.default_rng(21)
    for trial in range(1500):
        speed = rng.uniform(0.0, 0.8, NP + 1)
        kappa = rng.normal(0.0, 1.5, NP + 1) * (rng.random() < 0.8)  # some straight horizons
        if trial % 10 == 0:  # zeros of both signs, the speed limit
            speed[:3] = [0.0, -0.0, 0.6]
            kappa[3] = -0.0
        k = rng.normal(0.0, 0.2, 6) * (rng.random() < 0.9)  # some ideal geometries
        got = horizon(speed, kappa, k, True)
        assert got is not None
        for a, b in zip(got, _numpy_path(slip_map, speed, kappa, k, vmax)):
            assert _same_bits(a, b)
        ff, u_ref, crab = horizon(speed, kappa, k, False)
        assert crab is None and _same_bits(ff, got[0]) and _same_bits(u_ref, got[1])


def test_inputs_the_compiled_clips_would_change_go_to_the_numpy_path():
    horizon = SlipHorizon(SlipMap(), B, 0.6, NP, NC)
    speed, kappa = np.full(NP + 1, 0.4), np.zeros(NP + 1)
    assert horizon(speed, kappa, np.zeros(6), True) is not None
    nan_k = np.array([np.nan, 0.0, 0.0, 0.0, 0.0, 0.0])
    assert horizon(speed, kappa, nan_k, True) is None
    assert horizon(speed, kappa, np.array([np.inf, 0.0, 0.0, 0.0, 0.0, 0.0]), True) is None
    for bad in (np.nan, np.inf):
        s = speed.copy()
        s[4] = bad
        assert horizon(s, kappa, np.zeros(6), True) is None
    assert horizon(speed[:-1], kappa[:-1], np.zeros(6), True) is None  # another horizon length


def test_a_zero_speed_limit_or_a_bad_nc_is_refused():
    with pytest.raises(ValueError, match="max_speed_mps"):
        SlipHorizon(SlipMap(), B, 0.0, NP, NC)
    with pytest.raises(ValueError, match="control_steps"):
        SlipHorizon(SlipMap(), B, 0.6, 2, 3)


def test_results_are_copies_not_views_of_the_evaluation_buffers():
    """The law keeps them (OcpParameters, the fallback) while the next step evaluates again."""
    horizon = SlipHorizon(SlipMap(), B, 0.6, NP, NC)
    rng = np.random.default_rng(22)
    first = horizon(rng.uniform(0.1, 0.5, NP + 1), rng.normal(0, 1, NP + 1), np.zeros(6), True)
    kept = [np.copy(a) for a in first]
    horizon(rng.uniform(0.1, 0.5, NP + 1), rng.normal(0, 1, NP + 1), rng.normal(0, 0.1, 6), True)
    for a, b in zip(first, kept):
        assert np.array_equal(a, b)
