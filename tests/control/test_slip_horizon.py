"""The compiled slip-aware horizon numerics against the NumPy path they replace, bit for bit."""

import numpy as np
import pytest

from fakeclock import FakeClock
from trackmpc.control.controller import TrackingController
from trackmpc.control.slip_horizon import SlipHorizon
from trackmpc.feedforward import feedforward_speeds
from trackmpc.kinematics import ICR, body_velocity
from trackmpc.run import controller_config, prepare, run_setup
from trackmpc.slip import SlipMap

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
    "slip_map", [SlipMap(), SlipMap(max_yaw_rate_gain=1.0)], ids=["default", "gain-bound"]
)
def test_the_compiled_horizon_is_the_numpy_path_bit_for_bit(slip_map, vmax):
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


@pytest.mark.parametrize("variant", ["adaptive", "improved-plus"])
def test_a_closed_loop_with_and_without_the_fast_path_is_identical(variant):
    _, setup = prepare("paper-sim")
    config = controller_config(setup, variant)
    logs = []
    for fast in (True, False):
        c = TrackingController(setup.controller_vehicle, config, setup.reference, clock=FakeClock())
        assert c._law._slip_horizon is not None
        if not fast:
            c._law._slip_horizon = None
        logs.append(run_setup(setup, c, duration_s=15.0).log)
    for name, values in logs[0].columns.items():
        if name in ("solve_ms", "step_ms", "deadline_missed"):
            continue
        other = logs[1].columns[name]
        if values.dtype == object:
            assert list(values) == list(other), name
        else:
            assert np.array_equal(values, other, equal_nan=True), name
