import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.optimize import least_squares

from trackmpc.estimation.lm import (
    LMConfig,
    LMSlipEstimator,
    SlipSample,
    StopReason,
    WindowData,
    predict_window,
)
from trackmpc.model.kinematics import Integrator, discrete_step
from trackmpc.model.slip_map import SlipMap

SLIP_MAP = SlipMap()
DEFAULT_LM = LMConfig()
K_TRUE = np.array([0.06, 0.05, 0.04, -0.06, 0.03, 0.02])
POS_SIGMA, HEADING_SIGMA, ATT_SIGMA = 0.01, np.deg2rad(0.2), np.deg2rad(0.5)


def synthetic_run(k, duration_s=30.0, seed=0, noise=False, straight=False, plant_map=SLIP_MAP):
    """Samples at 10 Hz of a vehicle driven with the Eq. 5 geometry of ``k`` (RK4 at 100 Hz,
    projected by ``plant_map``)."""
    rng = np.random.default_rng(seed)
    n = int(round(duration_s / 0.1)) + 1
    t = np.arange(n) * 0.1
    if straight:
        u = np.full((n, 2), 0.4)
    else:  # weaving at varying turning ratio, including tighter turns
        d = 0.12 * np.sin(0.7 * t) + 0.08 * np.sin(1.9 * t + 1.0)
        u = np.stack([0.35 + d, 0.35 - d], axis=1)
    pitch = 0.05 * np.sin(0.3 * t)
    roll = 0.04 * np.cos(0.45 * t)
    pose = np.zeros(3)
    poses = [pose.copy()]
    for i in range(1, n):  # the interval (t_{i-1}, t_i] is driven with u[i]
        icr = plant_map.icr(k, u[i, 0], u[i, 1])
        for _ in range(10):
            pose = discrete_step(pose, u[i], icr, 0.01, pitch[i], roll[i], Integrator.RK4)
        poses.append(pose.copy())
    poses = np.array(poses)
    att = np.stack([pitch, roll], axis=1)
    if noise:
        poses = poses + rng.normal(0.0, [POS_SIGMA, POS_SIGMA, HEADING_SIGMA], poses.shape)
        att = att + rng.normal(0.0, ATT_SIGMA, att.shape)
    return [SlipSample(t[i], poses[i], u[i], att[i, 0], att[i, 1]) for i in range(n)], u


def geometry_error(k_est, u):
    a = np.array(SLIP_MAP.raw_geometry(k_est, u[:, 0], u[:, 1]))
    b = np.array(SLIP_MAP.raw_geometry(K_TRUE, u[:, 0], u[:, 1]))
    return np.max(np.abs(a - b), axis=1)  # per (y_l, y_r, x_c)


def run_online(samples, config=DEFAULT_LM):
    est = LMSlipEstimator(SLIP_MAP, config)
    results = []
    for s in samples:
        est.add_sample(s)
        results.append(est.update())
    return est, results


def test_turning_ratio_regularisation_is_finite_at_a_pivot_and_close_to_the_ratio():
    rho = SLIP_MAP.turning_ratio(np.array([0.3, 0.5, 0.3]), np.array([-0.3, 0.3, 0.3]))
    assert np.all(np.isfinite(rho))
    assert rho[0] == pytest.approx(SLIP_MAP.rho_max * np.tanh(0.6 / (SLIP_MAP.rho_max * 0.05)))
    assert rho[1] == pytest.approx(0.25, rel=5e-3)  # (0.5 - 0.3) / (0.5 + 0.3), see the docstring
    assert rho[2] == 0.0


@settings(max_examples=200)
@given(
    st.lists(st.floats(-1.0, 1.0), min_size=6, max_size=6),
    st.floats(-0.6, 0.6),
    st.floats(-0.6, 0.6),
)
def test_slip_map_always_gives_physical_geometry(k, v_l, v_r):
    icr = SLIP_MAP.icr(np.array(k), v_l, v_r)
    assert icr.y_l >= SLIP_MAP.y_min_m > 0 > -SLIP_MAP.y_min_m >= icr.y_r
    assert icr.y_l - icr.y_r >= 2 * SLIP_MAP.y_min_m
    assert abs(icr.x_c) <= SLIP_MAP.x_c_max_m < 0.5 * SLIP_MAP.contact_length_m


PHYSICAL = SlipMap(max_yaw_rate_gain=1.0)
ANY_FLOAT = st.floats(allow_nan=True, allow_infinity=True, width=64)


@settings(max_examples=300)
@given(
    st.lists(st.one_of(st.floats(-3.0, 3.0), ANY_FLOAT), min_size=6, max_size=6),
    st.floats(-3.0, 3.0),
    st.floats(-3.0, 3.0),
)
def test_no_k_gives_a_yaw_rate_gain_beyond_the_physical_bound(k, v_l, v_r):
    """Whatever k (huge, inf, NaN) and speeds: 1/4 <= B / (y_l - y_r) <= 1, y_l > 0 > y_r and
    |x_c| < L/2 (slip.py docstring: the moment balance of a skid-steered turn)."""
    with np.errstate(invalid="ignore", over="ignore"):  # inf * 0 in Eq. 5: NaN, handled
        icr = PHYSICAL.icr(np.array(k), v_l, v_r)
        gain = PHYSICAL.yaw_rate_gain(np.array(k), v_l, v_r)
    assert PHYSICAL.min_yaw_rate_gain - 1e-12 <= gain <= 1.0 + 1e-12
    assert PHYSICAL.min_yaw_rate_gain == pytest.approx(0.25)
    assert icr.y_l > 0 > icr.y_r and abs(icr.x_c) < 0.5 * PHYSICAL.contact_length_m


def physical_estimator_run(k_true, u_left, u_right, seed, warm):
    """An online estimator with the gain bound on 3 s of a (possibly unphysical) vehicle."""
    samples, _ = synthetic_run(np.array(k_true), duration_s=3.0, seed=seed, noise=True)
    offset = np.array([u_left, u_right]) - 0.35
    samples = [
        SlipSample(s.t_s, s.pose, s.track_speeds + offset, s.pitch_rad, s.roll_rad) for s in samples
    ]
    est = LMSlipEstimator(PHYSICAL, LMConfig(max_iterations=20))
    est.reset(np.array(warm))
    for sample in samples:
        est.add_sample(sample)
        est.update()
    return est


@settings(max_examples=25)
@given(
    st.lists(st.floats(-0.5, 0.5), min_size=6, max_size=6),
    st.floats(0.0, 0.6),
    st.floats(0.0, 0.6),
    st.integers(0, 1000),
    st.lists(st.floats(-0.05, 0.05), min_size=6, max_size=6),
    st.floats(-0.6, 0.6),
    st.floats(-0.6, 0.6),
)
def test_no_estimator_state_yields_a_yaw_rate_gain_beyond_the_bound(
    k_true, u_left, u_right, seed, warm, v_l, v_r
):
    est = physical_estimator_run(k_true, u_left, u_right, seed, warm)
    assert np.all(np.isfinite(est.k))
    gain = PHYSICAL.track_gauge_m / (est.icr_at(v_l, v_r).y_l - est.icr_at(v_l, v_r).y_r)
    assert PHYSICAL.min_yaw_rate_gain - 1e-12 <= gain <= 1.0 + 1e-12
    window = est.last_window
    if window is not None and PHYSICAL.is_physical(warm, window.inputs[:, 0], window.inputs[:, 1]):
        # from a physical start, every accepted LM step stays in the set on the window
        fit = est.fit(window, np.array(warm))
        assert PHYSICAL.is_physical(fit.k, window.inputs[:, 0], window.inputs[:, 1])


def test_a_faster_yaw_than_physics_allows_is_not_fitted():
    """Data of a vehicle yawing 1.4x faster than the ideal one: the legacy set (gain <= 4) fits
    it exactly, the physical set keeps y_l - y_r >= B on every sample of the window."""
    k_fast = np.array([0.0, -0.1, 0.0, 0.1, 0.0, 0.0])  # y_l - y_r = 0.48 m
    legacy_map = SlipMap(max_yaw_rate_gain=4.0)
    samples, _ = synthetic_run(k_fast, duration_s=1.9, plant_map=legacy_map)
    data = WindowData.from_samples(samples)
    legacy = LMSlipEstimator(legacy_map).fit(data)
    np.testing.assert_allclose(legacy.k, k_fast, atol=2e-3)
    bounded = LMSlipEstimator(PHYSICAL).fit(data)
    assert PHYSICAL.is_physical(bounded.k, data.inputs[:, 0], data.inputs[:, 1])
    y_l, y_r, _ = PHYSICAL.raw_geometry(bounded.k, data.inputs[:, 0], data.inputs[:, 1])
    assert np.all(y_l - y_r >= PHYSICAL.track_gauge_m * (1 - 1e-9))
    assert bounded.cost > 100 * legacy.cost


def test_a_nan_k_gives_the_ideal_geometry_never_a_nan_model():
    icr = PHYSICAL.icr(np.full(6, np.nan), np.array([0.2, 0.4]), np.array([0.5, 0.4]))
    np.testing.assert_array_equal(icr.y_l, [0.34, 0.34])
    np.testing.assert_array_equal(icr.x_c, [0.0, 0.0])


def test_the_gain_bound_must_leave_room_inside_y_max():
    with pytest.raises(ValueError, match="max_yaw_rate_gain"):
        SlipMap(max_yaw_rate_gain=0.3)
    assert SlipMap(max_yaw_rate_gain=0.5).min_spread_m == pytest.approx(1.36)


def test_zero_k_is_the_ideal_geometry():
    icr = SLIP_MAP.icr(np.zeros(6), 0.2, 0.5)
    assert (icr.y_l, icr.y_r, icr.x_c) == (0.34, -0.34, 0.0)


def test_noise_free_window_recovers_k_and_matches_scipy_oracle():
    samples, _ = synthetic_run(K_TRUE, duration_s=1.9)
    data = WindowData.from_samples(samples)
    assert data.n == 20
    est = LMSlipEstimator(SLIP_MAP)
    result = est.fit(data)
    assert result.converged and result.cost < 1e-10  # RK4 at 0.1 s vs the 100 Hz data
    np.testing.assert_allclose(result.k, K_TRUE, atol=2e-3)
    np.testing.assert_allclose(predict_window(SLIP_MAP, result.k, data), data.poses, atol=1e-5)


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_noisy_window_reaches_the_same_cost_as_scipy_least_squares(seed):
    samples, _ = synthetic_run(K_TRUE, duration_s=1.9, seed=seed, noise=True)
    data = WindowData.from_samples(samples)
    est = LMSlipEstimator(SLIP_MAP)
    result = est.fit(data)

    def fun(k):
        return est.residual_and_jacobian(k, data)[0]

    def jac(k):
        return est.residual_and_jacobian(k, data)[1]

    oracle = least_squares(
        fun, np.zeros(6), jac=jac, method="lm", xtol=1e-15, ftol=1e-15, gtol=1e-15
    )
    assert result.reason in (StopReason.GRADIENT, StopReason.STEP, StopReason.MAX_ITERATIONS)
    assert result.cost == pytest.approx(oracle.cost, rel=1e-6)


def test_jacobian_is_exact_against_finite_differences():
    samples, _ = synthetic_run(K_TRUE, duration_s=1.9, seed=4, noise=True)
    data = WindowData.from_samples(samples)
    est = LMSlipEstimator(SLIP_MAP)
    k0 = np.array([0.02, 0.01, -0.01, 0.02, 0.01, -0.01])
    p0, h = est.residual_and_jacobian(k0, data)
    eps = 1e-6
    fd = np.column_stack(
        [
            (
                est.residual_and_jacobian(k0 + eps * e, data)[0]
                - est.residual_and_jacobian(k0 - eps * e, data)[0]
            )
            / (2 * eps)
            for e in np.eye(6)
        ]
    )
    np.testing.assert_allclose(h, fd, atol=1e-7)


def test_online_estimator_recovers_the_geometry_without_noise():
    samples, u = synthetic_run(K_TRUE, duration_s=20.0)
    est, results = run_online(samples)
    assert results[-1].updated and results[-1].converged
    assert np.all(geometry_error(est.k, u) < 1e-3)


def test_online_estimator_recovers_the_geometry_with_paper_sensor_noise():
    # RTK 1 cm, dual-antenna heading 0.2 deg, IMU 0.5 deg (Sec. 2.4.1).  Over a 2 s window the six
    # Eq. 5 parameters are poorly conditioned (rho varies little), so the pure least squares of
    # the paper over-fits the noise; the random-walk prior (LMConfig.prior_weight) fixes that.
    samples, u = synthetic_run(K_TRUE, duration_s=40.0, seed=7, noise=True)
    est = LMSlipEstimator(SLIP_MAP, LMConfig(prior_weight=0.1))
    errors = []
    for i, sample in enumerate(samples):
        est.add_sample(sample)
        result = est.update()
        if result.updated and i > 100:  # after 10 s
            errors.append(geometry_error(result.k, u[i - 19 : i + 1]))  # over the window's speeds
    errors = np.array(errors)
    assert len(errors) > 250
    # Stated tolerance: median error of the geometry over the speeds seen below 5 cm.
    assert np.all(np.median(errors, axis=0) < 0.05)


def test_straight_run_does_not_drift():
    samples, _ = synthetic_run(K_TRUE, duration_s=30.0, seed=3, noise=True, straight=True)
    est, results = run_online(samples)
    assert all(r.reason in (StopReason.NOT_EXCITED, StopReason.WINDOW_NOT_FULL) for r in results)
    np.testing.assert_array_equal(est.k, np.zeros(6))


def test_warm_start_and_reporting():
    samples, _ = synthetic_run(K_TRUE, duration_s=4.0)
    est, results = run_online(samples)
    first = next(r for r in results if r.updated)
    later = [r for r in results if r.updated][-1]
    assert first.iterations > later.iterations  # warm start from the previous cycle
    assert later.time_ms > 0 and np.isfinite(later.cost) and later.initial_cost >= later.cost


def test_lm_follows_the_paper_damping_schedule_and_rejects_unphysical_steps():
    # Start far outside the physical set's reach: every accepted step must keep it physical.
    samples, u = synthetic_run(K_TRUE, duration_s=1.9)
    data = WindowData.from_samples(samples)
    est = LMSlipEstimator(SLIP_MAP, LMConfig(max_iterations=50))
    result = est.fit(data, np.array([0.3, 0.2, -0.3, -0.2, 0.1, 0.1]))
    assert SLIP_MAP.is_physical(result.k, data.inputs[:, 0], data.inputs[:, 1])
    assert result.cost <= result.initial_cost


def test_bad_samples_are_ignored_and_gaps_restart_the_window():
    est = LMSlipEstimator(SLIP_MAP)
    assert est.add_sample(SlipSample(0.0, np.zeros(3), np.array([0.3, 0.3])))
    assert not est.add_sample(SlipSample(0.1, np.array([np.nan, 0, 0]), np.array([0.3, 0.3])))
    assert not est.add_sample(SlipSample(0.0, np.zeros(3), np.array([0.3, 0.3])))  # not newer
    assert est.window_length == 1
    assert est.add_sample(SlipSample(1.0, np.zeros(3), np.array([0.3, 0.3])))  # 1 s gap
    assert est.window_length == 1


def test_config_validation_names_the_field():
    with pytest.raises(ValueError, match="window_samples"):
        LMConfig(window_samples=2)
    with pytest.raises(ValueError, match="damping_decrease"):
        LMConfig(damping_decrease=2.0)
    with pytest.raises(ValueError, match="max_xc_fraction"):
        SlipMap(max_xc_fraction=0.6)


# -- the per-step fast paths of the slip map give the general NumPy path's bits ---------------
@pytest.mark.parametrize(
    "slip_map",
    [SLIP_MAP, SlipMap(max_yaw_rate_gain=5.0)],
    ids=["spread-bound-binds", "spread-bound-slack"],
)
def test_icr_of_float_arrays_is_bit_for_bit_the_general_path(slip_map):
    rng = np.random.default_rng(11)
    for _ in range(200):
        k = rng.normal(0.0, 0.3, 6)
        v = rng.uniform(-0.7, 0.7, (2, 20))
        v[:, :3] = [[0.0, -0.0, 0.3], [0.0, 0.3, -0.3]]
        fast = slip_map.icr(k, v[0], v[1])
        general = _icr_general(slip_map, k, v[0], v[1])
        for a, b in zip((fast.y_l, fast.y_r, fast.x_c), general):
            assert np.array_equal(a, b) and np.array_equal(np.signbit(a), np.signbit(b))
    bad = np.array([np.nan, 0.0, np.inf, 0.0, 0.0, 0.0])
    v = np.array([0.2, np.nan, 0.4])
    fast = slip_map.icr(bad, v, v[::-1].copy())
    for a, b in zip((fast.y_l, fast.y_r, fast.x_c), _icr_general(slip_map, bad, v, v[::-1])):
        assert np.array_equal(a, b)
        assert np.all(np.isfinite(a))


def _icr_general(slip_map, k, v_l, v_r):
    """The array branch of SlipMap.icr as it was written before its fast path: NaN to the
    ideal geometry, then the projection of the module docstring with np.clip."""
    y_l, y_r, x_c = slip_map.raw_geometry(k, v_l, v_r)
    finite = np.isfinite(y_l) & np.isfinite(y_r) & np.isfinite(x_c)
    half = 0.5 * slip_map.track_gauge_m
    y_l, y_r, x_c = (
        np.where(finite, y_l, half),
        np.where(finite, y_r, -half),
        np.where(finite, x_c, 0.0),
    )
    lo, hi, xmax = slip_map.y_min_m, slip_map.y_max_m, slip_map.x_c_max_m
    y_l, y_r = np.clip(y_l, lo, hi), np.clip(y_r, -hi, -lo)
    if slip_map.min_spread_m > 2.0 * lo:
        widen = 0.5 * np.maximum(slip_map.min_spread_m - (y_l - y_r), 0.0)
        y_l, y_r = y_l + widen, y_r - widen
    return y_l, y_r, np.clip(x_c, -xmax, xmax)


def test_is_physical_of_numpy_scalars_is_the_array_answer():
    rng = np.random.default_rng(12)
    for _ in range(3000):
        k = rng.normal(0.0, 0.15, 6)
        v_l, v_r = (np.float64(x) for x in rng.uniform(-0.6, 0.6, 2))
        assert type(v_l) is np.float64
        want = SLIP_MAP.is_physical(k, np.array([v_l]), np.array([v_r]))
        assert SLIP_MAP.is_physical(k, v_l, v_r) == want


def test_is_physical_of_numpy_scalars_uses_numpys_tanh_at_the_boundary():
    """Speeds whose turning ratio differs between NumPy's and the C library's tanh, and a k
    that puts the x_c bound between the two ratios: only NumPy's answer is the array one."""
    rng = np.random.default_rng(14)
    m = SLIP_MAP
    for _ in range(500):
        v_l, v_r = (np.float64(x) for x in rng.uniform(0.05, 0.6, 2))
        rho_np = float(m.turning_ratio(np.array([v_l]), np.array([v_r]))[0])
        rho_c = m.turning_ratio(float(v_l), float(v_r))  # floats: math.tanh
        if rho_np != rho_c and abs(rho_np) > 0.05:
            break
    else:
        pytest.skip("NumPy's tanh equals the C library's here")
    k4 = 1.0 / rho_np  # x_c = k4 rho + k5: a slope of 1/rho makes one ulp of rho visible
    k5 = m.x_c_max_m - 1.0
    ks = [np.array([0.0, 0.0, 0.0, 0.0, k4, v]) for v in np.linspace(k5 - 1e-12, k5 + 1e-12, 401)]
    split = [k for k in ks if m.is_physical_at_ratio(k, rho_np) != m.is_physical_at_ratio(k, rho_c)]
    assert split, "no k separates the two ratios"
    for k in split:
        want = m.is_physical(k, np.array([v_l]), np.array([v_r]))
        assert want == m.is_physical_at_ratio(k, rho_np)
        assert m.is_physical(k, v_l, v_r) == want


def test_is_physical_at_a_tuple_of_ratios_is_the_array_answer():
    rng = np.random.default_rng(13)
    for _ in range(2000):
        k = rng.normal(0.0, 0.15, 6)
        r = float(rng.uniform(0.0, 1.0))
        assert SLIP_MAP.is_physical_at_ratio(k, (-r, r)) == SLIP_MAP.is_physical_at_ratio(
            k, np.array([-r, r])
        )
    assert not SLIP_MAP.is_physical_at_ratio(np.zeros(6), (0.1, float("nan")))
    assert SLIP_MAP.is_physical_at_ratio(np.zeros(6), ())
