import numpy as np
import pytest

from trackmpc.model.feedforward import curvature, feedforward_speeds
from trackmpc.model.kinematics import ICR, body_velocity


def circle(radius, n=400, arc=1.5 * np.pi, clockwise=False, rng=None):
    t = np.linspace(0.0, arc, n)
    if rng is not None:  # unevenly spaced samples
        t = np.sort(np.concatenate([[0.0, arc], rng.uniform(0.0, arc, n - 2)]))
    sign = -1.0 if clockwise else 1.0
    return np.stack([radius * np.cos(sign * t), radius * np.sin(sign * t)], axis=1)


@pytest.mark.parametrize("radius", [1.0, 2.5, 10.0])
def test_circle_gives_one_over_radius(radius):
    kappa = curvature(circle(radius))
    np.testing.assert_allclose(kappa[5:-5], 1.0 / radius, atol=1e-3)


def test_right_turn_is_negative_and_straight_line_is_zero():
    assert np.all(curvature(circle(2.0, clockwise=True))[5:-5] < 0)
    line = np.stack([np.linspace(0, 10, 50), 0.5 * np.linspace(0, 10, 50)], axis=1)
    np.testing.assert_allclose(curvature(line), 0.0, atol=1e-9)


def test_unevenly_spaced_points():
    rng = np.random.default_rng(3)
    kappa = curvature(circle(3.0, n=600, rng=rng))
    np.testing.assert_allclose(kappa[10:-10], 1.0 / 3.0, atol=1e-3)


def test_bad_points_are_rejected():
    with pytest.raises(ValueError, match="at least 3"):
        curvature(np.zeros((2, 2)))
    with pytest.raises(ValueError, match="NaN"):
        curvature(np.array([[0.0, 0.0], [1.0, np.nan], [2.0, 0.0]]))
    with pytest.raises(ValueError, match="repeated points"):
        curvature(np.array([[0.0, 0.0], [0.0, 0.0], [2.0, 0.0]]))
    with pytest.raises(ValueError, match="delta"):
        curvature(circle(1.0), delta=0.0)


def test_paper_feedforward_eqs_7_to_10():
    u = feedforward_speeds(0.4, 0.5, 0.68)
    omega = 0.4 * 0.5
    np.testing.assert_allclose(u, [0.4 - 0.34 * omega, 0.4 + 0.34 * omega])


def test_slip_aware_feedforward_realises_the_requested_motion():
    icr = ICR(0.45, -0.41, 0.03)
    speeds = np.array([0.3, 0.4, 0.5])
    kappa = np.array([0.2, -0.4, 0.1])
    u = feedforward_speeds(speeds, kappa, 0.68, icr=icr)
    v_x, _, omega = body_velocity(u[:, 0], u[:, 1], icr)
    np.testing.assert_allclose(v_x, speeds, atol=1e-12)
    np.testing.assert_allclose(omega, speeds * kappa, atol=1e-12)
    # Ideal ICR: identical to the paper's form.
    np.testing.assert_allclose(
        feedforward_speeds(speeds, kappa, 0.68, icr=ICR.ideal(0.68)),
        feedforward_speeds(speeds, kappa, 0.68),
    )


def test_feedforward_is_clipped_to_the_amplitude_limit():
    u = feedforward_speeds(0.55, 2.0, 0.68, max_speed_mps=0.6)
    assert np.all(np.abs(u) <= 0.6)


@pytest.mark.parametrize("max_speed", [0.6, np.inf, 0.0])
def test_the_horizon_fast_path_gives_the_stack_and_clip_result(max_speed):
    rng = np.random.default_rng(3)
    speed = np.concatenate([rng.uniform(0.0, 0.8, 17), [0.0, -0.0, 0.6]])
    kappa = np.concatenate([rng.normal(0.0, 1.0, 17), [0.0, 2.0, -3.0]])
    for icr in (None, ICR(y_l=0.5, y_r=-0.3, x_c=0.05)):
        got = feedforward_speeds(speed, kappa, 0.68, max_speed, icr)
        geometry = ICR.ideal(0.68) if icr is None else icr
        omega = speed * kappa  # Eq. 7, then Eqs. 8-10 in the code's order
        v_l, v_r = speed - geometry.y_l * omega, speed - geometry.y_r * omega
        want = np.clip(np.stack([v_l, v_r], axis=-1), -max_speed, max_speed)
        assert np.array_equal(got, want) and np.array_equal(np.signbit(got), np.signbit(want))
