"""GNSS beyond white noise (trackmpc.sim.gnss, trackmpc.sim.sensors): closed-form oracles.

Gauss-Markov variance and autocorrelation (any epoch spacing), the alternating-renewal fixed
fraction of the float episodes, the lever-arm offset for a known roll and pitch, the
dual-antenna heading noise from the baseline, the receiver epoch and latency arithmetic, and the
world's delayed state.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from trackmpc.errors import InvalidParameterError
from trackmpc.interfaces import FixQuality
from trackmpc.model.vehicle import VehicleParams
from trackmpc.sim.base import PlantState
from trackmpc.sim.gnss import (
    STREAM_CORRELATED,
    CanopyConfig,
    CanopyZone,
    GnssErrors,
    _gauss_markov,
    stream,
)
from trackmpc.sim.sensors import SensorConfig, SensorSuite

SEQ = np.random.SeedSequence(7)
VEHICLE = VehicleParams()
QUIET = dict(
    position_sigma_m=0.0,
    height_sigma_m=0.0,
    heading_sigma_rad=0.0,
    imu_static_sigma_rad=0.0,
    imu_dynamic_sigma_rad=0.0,
)


def _errors(**kw) -> GnssErrors:
    args = dict(
        white_sigma_m=0.0,
        correlated_sigma_m=0.0,
        correlated_tau_s=10.0,
        canopy=CanopyConfig(),
        baseline_sigma_m=None,
        seed_seq=SEQ,
    )
    args.update(kw)
    return GnssErrors(**args)


# ------------------------------------------------------------------ Gauss-Markov
@pytest.mark.parametrize("dt", [0.1, 0.37, 5.0])
def test_gauss_markov_step_is_exact_for_any_spacing(dt):
    """From a stationary ensemble, one step keeps var = sigma^2 and has cov = e^{-dt/tau}."""
    rng = np.random.default_rng(1)
    sigma, tau, n = 0.02, 3.0, 400_000
    b0 = sigma * rng.standard_normal(n)
    b1 = _gauss_markov(b0, sigma, tau, dt, rng.standard_normal(n))
    se = sigma**2 * math.sqrt(2.0 / n)  # standard error of a variance estimate
    assert np.var(b1) == pytest.approx(sigma**2, abs=5 * se)
    assert np.mean(b0 * b1) == pytest.approx(math.exp(-dt / tau) * sigma**2, abs=5 * se)


def test_correlated_error_series_has_the_gauss_markov_autocorrelation():
    sigma, tau, dt, n = 0.01, 2.0, 0.1, 60_000
    model = _errors(correlated_sigma_m=sigma, correlated_tau_s=tau)
    e = np.array([model.epoch(k * dt, 0.0, 0.0).error_m for k in range(n)])
    x = e[:, 0]
    # effective sample size of a Gauss-Markov series ~ n dt / (2 tau)
    n_eff = n * dt / (2.0 * tau)
    assert np.var(x) == pytest.approx(sigma**2, rel=4 * math.sqrt(2.0 / n_eff))
    assert np.std(e[:, 2]) == pytest.approx(2.0 * np.std(x), rel=0.1)  # vertical: twice
    for lag in (1, 10, 20):
        rho = np.mean(x[:-lag] * x[lag:]) / np.var(x)
        assert rho == pytest.approx(math.exp(-lag * dt / tau), abs=4 / math.sqrt(n_eff))


def test_streams_are_children_of_the_seed_sequence_and_independent():
    a = stream(SEQ, STREAM_CORRELATED).standard_normal(4)
    b = np.random.default_rng(np.random.SeedSequence(7).spawn(STREAM_CORRELATED + 1)[-1])
    assert np.array_equal(a, b.standard_normal(4))


# ------------------------------------------------------------------ float episodes
def test_fixed_fraction_is_the_alternating_renewal_value():
    """Fixed for a Poisson distance to the next episode (mean 1/(rate v) s), float for an
    exponential time of mean T: fixed fraction = 1 / (1 + rate v T)."""
    rate, mean_s, v, dt, n = 0.2, 4.0, 0.5, 0.1, 120_000
    model = _errors(canopy=CanopyConfig(float_rate_per_m=rate, mean_float_s=mean_s))
    quality = [model.epoch(k * dt, k * dt * v, 0.0).fix_quality for k in range(n)]
    fixed = np.mean([q is FixQuality.RTK_FIXED for q in quality])
    # one epoch of float is added per episode by the discrete check (it ends at the first
    # epoch past its end time)
    expected = 1.0 / (1.0 + rate * v * (mean_s + 0.5 * dt))
    episodes = n * dt / (1.0 / (rate * v) + mean_s)
    assert fixed == pytest.approx(expected, abs=4 * 0.5 / math.sqrt(episodes))


def test_float_error_starts_at_zero_and_reports_the_receiver_flag():
    canopy = CanopyConfig(
        float_rate_per_m=50.0, mean_float_s=1e6, float_sigma_m=0.2, float_tau_s=1.0
    )
    model = _errors(white_sigma_m=0.005, correlated_sigma_m=0.0, canopy=canopy)
    first = model.epoch(0.0, 0.0, 0.0)
    assert first.fix_quality is FixQuality.RTK_FIXED  # no distance travelled yet
    assert first.position_sigma_m == pytest.approx(0.005)
    start = model.epoch(0.1, 1.0, 0.0)  # 1 m at 50 episodes per metre: certain
    assert start.fix_quality is FixQuality.RTK_FLOAT and start.position_sigma_m == 0.2
    assert np.array_equal(start.error_m, np.zeros(3))
    errors = np.array(
        [model.epoch(0.1 * k, 1.0 + 0.04 * k, 0.0).error_m[0] for k in range(2, 5000)]
    )
    assert np.std(errors) == pytest.approx(0.2, rel=0.15)


def test_float_episodes_start_only_inside_the_zones():
    zone = CanopyZone(x_min_m=10.0, x_max_m=20.0, y_min_m=-1.0, y_max_m=1.0)
    model = _errors(canopy=CanopyConfig(float_rate_per_m=5.0, mean_float_s=0.05, zones=(zone,)))
    for k in range(2000):
        x = 0.01 * k  # 0 .. 20 m
        q = model.epoch(0.1 * k, x, 0.0).fix_quality
        if x < 10.0:
            assert q is FixQuality.RTK_FIXED
    with pytest.raises(InvalidParameterError, match="CanopyZone.x_max_m"):
        CanopyZone(x_min_m=1.0, x_max_m=0.0, y_min_m=0.0, y_max_m=1.0)


# ------------------------------------------------------------------ the sensor suite
def _suite(vehicle=VEHICLE, seed=3, **cfg) -> SensorSuite:
    return SensorSuite(vehicle, SensorConfig(**{**QUIET, **cfg}), np.random.default_rng(seed))


@pytest.mark.parametrize(
    "theta,pitch,roll", [(0.0, 0.0, math.radians(6.0)), (0.0, 0.04, -0.05), (1.2, -0.03, 0.08)]
)
def test_lever_arm_moves_the_fix_by_the_rotated_mast(theta, pitch, roll):
    h = 1.0
    vehicle = VehicleParams(gnss_antenna_m=(0.0, 0.0, h))
    state = PlantState(x_m=2.0, y_m=-1.0, z_m=0.3, theta_rad=theta, pitch_rad=pitch, roll_rad=roll)
    m = _suite(vehicle).measure(0.0, state, np.zeros(2), 0.1)
    # closed form of R = Rz Ry Rx applied to (0, 0, h)
    ct, st = math.cos(theta), math.sin(theta)
    cb, sb, cg, sg = math.cos(pitch), math.sin(pitch), math.cos(roll), math.sin(roll)
    assert m.x_m - state.x_m == pytest.approx(h * (ct * sb * cg + st * sg), abs=1e-15)
    assert m.y_m - state.y_m == pytest.approx(h * (st * sb * cg - ct * sg), abs=1e-15)
    assert m.z_m - state.z_m == pytest.approx(h * cb * cg, abs=1e-15)
    if theta == 0.0 and pitch == 0.0:  # the example: 6 deg of roll ~ 10 cm sideways
        assert m.y_m - state.y_m == pytest.approx(-0.1045, abs=1e-4)


def test_dual_antenna_heading_noise_is_sqrt2_baseline_sigma_over_baseline():
    baseline, s_b = 0.8, 0.002
    sensors = _suite(antenna_baseline_m=baseline, baseline_sigma_m=s_b, seed=11)
    replay = np.random.default_rng(11)
    for k in range(50):
        m = sensors.measure(0.1 * k, PlantState(theta_rad=0.3), np.zeros(2), 0.1)
        normal = replay.standard_normal(6)
        replay.random(4)
        assert m.theta_rad - 0.3 == pytest.approx(
            math.sqrt(2.0) * s_b / baseline * normal[3], abs=1e-15
        )


@pytest.mark.parametrize(
    "latency,offset,t,expected",
    [
        (0.0, 0.0, 0.7, 0.7),
        (0.05, 0.0, 0.7, 0.6),
        (0.05, 0.03, 0.7, 0.63),
        (0.0, 0.03, 0.7, 0.63),
        (0.12, 0.03, 0.7, 0.53),
    ],
)
def test_receiver_epoch_is_the_newest_one_at_least_latency_old(latency, offset, t, expected):
    sensors = _suite(latency_s=latency, epoch_offset_s=offset)
    assert sensors.gnss_epoch_s(t) == pytest.approx(expected, abs=1e-12)


def test_epoch_offset_must_be_inside_one_period():
    with pytest.raises(InvalidParameterError, match="SensorConfig.epoch_offset_s"):
        SensorConfig(epoch_offset_s=0.1)


def test_delayed_fix_reports_the_vehicle_where_it_was():
    """A noise-free vehicle driving straight at constant speed: the fix lags by the age."""
    from trackmpc.scenario.spec import build, load_scenario

    sc = load_scenario(
        "figure-eight-nominal",
        {
            "reference": {"shape": "straight", "params": {"length_m": 10.0}, "speed_mps": 0.4},
            "sensors": {"noise": False, "latency_s": 0.05, "epoch_offset_s": 0.03},
        },
    )
    from trackmpc.sim.world import SimulatedVehicle

    setup = build(sc)
    world = SimulatedVehicle(setup)
    for _ in range(60):
        world.advance(np.array([0.4, 0.4]), setup.period_s)
    t = 60 * setup.period_s
    m = world.measure(t, setup.period_s)
    t_epoch = world.sensors.gnss_epoch_s(t)
    assert t - t_epoch == pytest.approx(0.07, abs=1e-9)
    past = world.state_at(t_epoch)
    assert m.x_m == pytest.approx(past.x_m, abs=1e-12)
    speed = world.state.v_x_mps
    assert world.state.x_m - m.x_m == pytest.approx(speed * 0.07, rel=1e-3)
