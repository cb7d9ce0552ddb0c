import casadi as ca
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from trackmpc.model.kinematics import (
    ICR,
    Integrator,
    body_velocity,
    discrete_step,
    pose_rate,
    wrap_angle,
)

B = 0.68
speeds = st.floats(-0.6, 0.6)
angles = st.floats(-0.5, 0.5)


@given(speeds, speeds, st.floats(-np.pi, np.pi))
def test_ideal_icr_is_differential_drive(v_l, v_r, theta):
    rate = pose_rate([0.0, 0.0, theta], [v_l, v_r], ICR.ideal(B))
    v = 0.5 * (v_l + v_r)
    np.testing.assert_allclose(
        rate, [v * np.cos(theta), v * np.sin(theta), (v_r - v_l) / B], atol=1e-12
    )


def test_equal_speeds_go_straight_and_opposite_speeds_rotate_in_place():
    icr = ICR(0.45, -0.40, 0.05)
    rate = pose_rate([1.0, 2.0, 0.3], [0.4, 0.4], icr)
    np.testing.assert_allclose(rate, [0.4 * np.cos(0.3), 0.4 * np.sin(0.3), 0.0], atol=1e-12)
    spin = pose_rate([0.0, 0.0, 0.0], [-0.3, 0.3], ICR.ideal(B))
    np.testing.assert_allclose(spin[:2], [0.0, 0.0], atol=1e-12)
    assert spin[2] == pytest.approx(0.6 / B)


@given(
    speeds,
    speeds,
    st.floats(-np.pi, np.pi),
    st.floats(0.2, 0.6),
    st.floats(-0.6, -0.2),
    st.floats(-0.3, 0.3),
)
def test_zero_attitude_equals_planar_eq3(v_l, v_r, theta, y_l, y_r, x_c):
    icr = ICR(y_l, y_r, x_c)
    v_x, v_y, omega = body_velocity(v_l, v_r, icr)
    # Eq. 3 written independently: R(theta) [v_x, v_y, omega]
    expected = [
        np.cos(theta) * v_x - np.sin(theta) * v_y,
        np.sin(theta) * v_x + np.cos(theta) * v_y,
        omega,
    ]
    np.testing.assert_allclose(
        pose_rate([0, 0, theta], [v_l, v_r], icr, 0.0, 0.0), expected, atol=1e-12
    )


def test_xc_gives_lateral_velocity_minus_xc_omega():
    icr = ICR(0.4, -0.38, 0.12)
    v_x, v_y, omega = body_velocity(0.2, 0.5, icr)
    assert v_y == pytest.approx(-0.12 * omega)
    assert omega == pytest.approx(0.3 / 0.78)


@settings(max_examples=50)
@given(speeds, speeds, st.floats(-np.pi, np.pi), angles, angles)
def test_terrain_model_is_rotation_of_body_velocity(v_l, v_r, theta, pitch, roll):
    icr = ICR(0.42, -0.39, 0.07)
    v_x, v_y, _ = body_velocity(v_l, v_r, icr)

    def rot(axis, a):
        c, s = np.cos(a), np.sin(a)
        return {
            "z": np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]]),
            "y": np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]]),
            "x": np.array([[1, 0, 0], [0, c, -s], [0, s, c]]),
        }[axis]

    world = rot("z", theta) @ rot("y", pitch) @ rot("x", roll) @ np.array([v_x, v_y, 0.0])
    np.testing.assert_allclose(
        pose_rate([0, 0, theta], [v_l, v_r], icr, pitch, roll)[:2], world[:2], atol=1e-12
    )


def test_casadi_and_numpy_evaluate_the_same_model():
    p, u = ca.SX.sym("p", 3), ca.SX.sym("u", 2)
    yl, yr, xc, beta, gamma = (ca.SX.sym(n) for n in ("yl", "yr", "xc", "b", "g"))
    f = ca.Function(
        "f", [p, u, yl, yr, xc, beta, gamma], [pose_rate(p, u, ICR(yl, yr, xc), beta, gamma)]
    )
    args = ([0.3, -1.0, 0.7], [0.25, 0.55], 0.41, -0.37, 0.06, 0.08, -0.05)
    np.testing.assert_allclose(
        np.asarray(f(*args)).ravel(),
        pose_rate(args[0], args[1], ICR(*args[2:5]), args[5], args[6]),
        atol=1e-14,
    )


def _circle_error(integrator, dt):
    icr = ICR(0.40, -0.38, 0.0)
    u = np.array([0.25, 0.45])
    v_x, _, omega = body_velocity(u[0], u[1], icr)
    radius = v_x / omega
    pose = np.zeros(3)
    steps = int(round(10.0 / dt))
    for _ in range(steps):
        pose = discrete_step(pose, u, icr, dt, integrator=integrator)
    t = steps * dt
    expected = [radius * np.sin(omega * t), radius * (1 - np.cos(omega * t)), omega * t]
    return np.max(np.abs(pose - expected))


def test_integrated_constant_turn_is_the_closed_form_circle():
    assert _circle_error(Integrator.RK4, 0.01) < 1e-9
    # Forward Euler (Eq. 13) is first order: halving the step halves the error.
    e1, e2 = _circle_error(Integrator.EULER, 0.02), _circle_error(Integrator.EULER, 0.01)
    assert 1.8 < e1 / e2 < 2.2


def test_icr_validation():
    with pytest.raises(ValueError, match="y_l must be greater"):
        ICR(-0.3, 0.3, 0.0)
    with pytest.raises(ValueError, match="x_c"):
        ICR(0.3, -0.3, float("nan"))
    with pytest.raises(ValueError, match="track_gauge_m"):
        ICR.ideal(0.0)


def test_wrap_angle_range():
    a = wrap_angle(np.array([np.pi, -np.pi, 3 * np.pi, 0.1, -7.0]))
    assert np.all(a > -np.pi) and np.all(a <= np.pi)
    np.testing.assert_allclose(np.cos(a), np.cos([np.pi, -np.pi, 3 * np.pi, 0.1, -7.0]), atol=1e-12)


@settings(max_examples=60, deadline=None)
@given(
    st.floats(-0.6, 0.6),
    st.floats(-0.6, 0.6),
    st.floats(-3.2, 3.2),
    st.floats(0.2, 0.5),
    st.floats(-0.5, -0.2),
    st.floats(-0.2, 0.2),
    st.floats(-0.2, 0.2),
    st.floats(-0.2, 0.2),
    st.sampled_from([Integrator.EULER, Integrator.RK4]),
)
def test_the_scalar_fast_path_equals_the_casadi_model(
    v_l, v_r, theta, y_l, y_r, x_c, pitch, roll, integrator
):
    """discrete_step on floats (the per-step path, Python math) against the same step built
    symbolically and evaluated by CasADi."""
    icr = ICR(y_l, y_r, x_c)
    pose = np.array([1.0, -2.0, theta])
    fast = discrete_step(pose, (v_l, v_r), icr, 0.1, pitch, roll, integrator)
    z = ca.SX.sym("z", 3)
    sym = ca.Function(
        "f", [z], [discrete_step(z, ca.DM([v_l, v_r]), icr, 0.1, pitch, roll, integrator)]
    )
    np.testing.assert_allclose(fast, np.array(sym(pose)).ravel(), rtol=0, atol=1e-12)
    assert isinstance(fast, np.ndarray) and fast.shape == (3,)


def test_wrap_angle_of_a_float_equals_the_array_path():
    xs = np.concatenate(
        [
            np.linspace(-40.0, 40.0, 20001),
            [np.pi, -np.pi, 3 * np.pi, -3 * np.pi, 0.0, 2 * np.pi, 1e6, -1e6],
        ]
    )
    scalar = np.array([wrap_angle(float(x)) for x in xs])
    np.testing.assert_array_equal(scalar, wrap_angle(xs))
    assert np.all(scalar > -np.pi) and np.all(scalar <= np.pi)
    assert np.isnan(wrap_angle(float("inf"))) and np.isnan(wrap_angle(float("nan")))


def test_wrap_angle_of_a_numpy_scalar_is_the_array_value():
    rng = np.random.default_rng(4)
    values = list(rng.normal(0.0, 20.0, 2000)) + [
        np.pi,
        -np.pi,
        3 * np.pi,
        -3 * np.pi,
        0.0,
        -0.0,
        2 * np.pi,
        np.inf,
        np.nan,
    ]
    for v in values:
        got = wrap_angle(np.float64(v))
        with np.errstate(invalid="ignore"):  # np.mod of inf: the array path's NaN
            want = wrap_angle(np.array([v]))[0]
        assert type(got) is float
        assert (got == want and np.signbit(got) == np.signbit(want)) or (
            np.isnan(got) and np.isnan(want)
        )
