"""Tests of the GNSS / IMU / encoder models and the fault injection."""

from __future__ import annotations

import math

import numpy as np
import pytest

from trackmpc.model.kinematics import wrap_angle
from trackmpc.model.vehicle import VehicleParams
from trackmpc.sim.base import PlantState
from trackmpc.sim.sensors import FaultKind, SensorConfig, SensorFault, SensorSuite

VEHICLE = VehicleParams()
DEFAULT_CONFIG = SensorConfig()
PERIOD = 0.1
N = 5000
STILL = PlantState(
    x_m=3.0, y_m=-2.0, z_m=0.5, theta_rad=math.pi - 1e-3, pitch_rad=0.05, roll_rad=-0.03
)
TURNING = STILL.replace(v_x_mps=0.5, omega_radps=1.0)


def suite(config: SensorConfig = DEFAULT_CONFIG, seed: int = 0) -> SensorSuite:
    return SensorSuite(VEHICLE, config, np.random.default_rng(seed))


def samples(
    sensors: SensorSuite, state: PlantState, n: int = N, speeds: tuple[float, float] = (0.3, 0.3)
) -> list:
    return [sensors.measure(k * PERIOD, state, np.array(speeds), PERIOD) for k in range(n)]


def assert_noise(errors: np.ndarray, sigma: float) -> None:
    """Mean and std of n draws inside 4-sigma sampling bands (std of std ~ sigma / sqrt(2n))."""
    n = len(errors)
    assert abs(np.mean(errors)) < 4 * sigma / math.sqrt(n)
    assert abs(np.std(errors) - sigma) < 4 * sigma / math.sqrt(2 * n)


# ---------------------------------------------------------------- noise statistics
def test_gnss_noise_matches_its_settings() -> None:
    cfg = SensorConfig()
    ms = samples(suite(cfg), STILL)
    assert_noise(np.array([m.x_m for m in ms]) - STILL.x_m, cfg.position_sigma_m)
    assert_noise(np.array([m.y_m for m in ms]) - STILL.y_m, cfg.position_sigma_m)
    assert_noise(np.array([m.z_m for m in ms]) - STILL.z_m, cfg.height_sigma_m)
    # x and y noise are independent.
    assert abs(np.corrcoef([m.x_m for m in ms], [m.y_m for m in ms])[0, 1]) < 4 / math.sqrt(N)


def test_heading_noise_is_wrapped_and_matches_its_setting() -> None:
    cfg = SensorConfig(heading_sigma_rad=math.radians(0.2))
    ms = samples(suite(cfg), STILL)  # true heading 1 mrad below pi: wrapping happens often
    theta = np.array([m.theta_rad for m in ms])
    assert np.all((theta > -math.pi) & (theta <= math.pi))
    assert np.any(theta < 0) and np.any(theta > 0)
    assert_noise(wrap_angle(theta - STILL.theta_rad), math.radians(0.2))


def test_imu_noise_is_static_at_rest_and_dynamic_when_turning() -> None:
    cfg = SensorConfig()
    still = samples(suite(cfg), STILL)
    assert_noise(np.array([m.pitch_rad for m in still]) - STILL.pitch_rad, math.radians(0.1))
    assert_noise(np.array([m.roll_rad for m in still]) - STILL.roll_rad, math.radians(0.1))
    turning = samples(suite(cfg), TURNING)
    assert_noise(np.array([m.pitch_rad for m in turning]) - STILL.pitch_rad, math.radians(0.5))
    # Half the yaw-rate threshold: half-way between static and dynamic accuracy.
    half = STILL.replace(omega_radps=0.5 * cfg.imu_dynamic_yaw_rate_radps)
    assert_noise(
        np.array([m.roll_rad for m in samples(suite(cfg), half)]) - STILL.roll_rad,
        math.radians(0.3),
    )


def test_imu_is_dynamic_under_longitudinal_acceleration() -> None:
    sensors = suite(SensorConfig())
    errors = []
    for k in range(N):  # accelerating at 1 m/s^2 (> 0.5 m/s^2 threshold), never turning
        state = STILL.replace(v_x_mps=0.1 * (k % 10))
        if k % 10 == 0:
            sensors.reset()
        errors.append(
            sensors.measure(k * PERIOD, state, np.zeros(2), PERIOD).pitch_rad - STILL.pitch_rad
        )
    errors = np.array(errors).reshape(-1, 10)[:, 1:].ravel()  # first sample has no history
    assert_noise(errors, math.radians(0.5))


# ---------------------------------------------------------------- encoders
def test_encoder_quantisation_step() -> None:
    r, ppr = VEHICLE.sprocket_radius_m, 1024
    step = 2 * math.pi * r / (ppr * PERIOD)
    assert step == pytest.approx(6.75e-3, rel=1e-3)
    true = (0.3137, -0.2011)
    ms = samples(suite(), STILL, n=200, speeds=true)
    speeds = np.array([m.track_speeds for m in ms])
    counts = speeds / step
    np.testing.assert_allclose(counts, np.round(counts), atol=1e-9)  # whole pulses
    assert np.all(np.abs(speeds - true) < step)
    assert set(np.unique(np.round(counts[:, 0]))) == {46.0, 47.0}  # 46.48 pulses per period
    np.testing.assert_allclose(speeds.mean(axis=0), true, atol=step / 20)


def test_encoder_long_run_distance_is_exact_with_accumulation() -> None:
    sensors = suite()
    pulse = 2 * math.pi * VEHICLE.sprocket_radius_m / 1024
    travel, total_speed_time = np.zeros(2), np.zeros(2)
    rng = np.random.default_rng(7)
    sub = 0.01
    for k in range(1000):
        for j in range(10):  # plant sub-steps between samples, varying speed, reversing
            t = k * PERIOD + j * sub
            v = np.array([0.5 * math.sin(0.3 * t), 0.4 * math.cos(0.2 * t)]) + 0.01 * rng.random(2)
            sensors.accumulate(v, sub)
            travel += v * sub
        m = sensors.measure((k + 1) * PERIOD, STILL, np.zeros(2), PERIOD)
        total_speed_time += m.track_speeds * PERIOD
    assert np.all(np.abs(sensors.counted_distance_m - travel) < pulse)
    np.testing.assert_allclose(total_speed_time, sensors.counted_distance_m, atol=1e-9)


def test_encoder_without_period_gives_nan() -> None:
    m = suite().measure(0.0, STILL, np.array([0.3, 0.3]), 0.0)
    assert math.isnan(m.v_sl_mps) and math.isnan(m.v_sr_mps)
    assert math.isfinite(m.x_m)


# ---------------------------------------------------------------- determinism
def stream(seed: int, config: SensorConfig = DEFAULT_CONFIG) -> np.ndarray:
    ms = samples(suite(config, seed), TURNING, n=100)
    return np.array(
        [
            [
                m.t_s,
                m.x_m,
                m.y_m,
                m.z_m,
                m.theta_rad,
                m.pitch_rad,
                m.roll_rad,
                m.v_sl_mps,
                m.v_sr_mps,
            ]
            for m in ms
        ]
    )


def test_same_seed_same_stream_other_seed_other_stream() -> None:
    np.testing.assert_array_equal(stream(42), stream(42))
    assert not np.allclose(stream(42)[:, 1:7], stream(43)[:, 1:7])


def test_reset_restarts_the_encoders_but_not_the_rng() -> None:
    sensors = suite()
    first = samples(sensors, STILL, n=3)
    sensors.reset()
    again = samples(sensors, STILL, n=3)
    assert [m.v_sl_mps for m in first] == [m.v_sl_mps for m in again]
    assert first[0].x_m != again[0].x_m


# ---------------------------------------------------------------- faults
T0, DURATION = 2.0, 1.0  # window [2.0, 3.0): samples 20..29


def with_fault(
    kind: FaultKind,
    magnitude: float = 0.0,
    probability: float = 1.0,
    speeds: tuple[float, float] = (0.3, 0.3),
) -> tuple[list, list, np.ndarray]:
    """Measurements with and without the fault (same seed) and the in-window mask."""
    fault = SensorFault(
        kind=kind, t_start_s=T0, duration_s=DURATION, magnitude=magnitude, probability=probability
    )
    faulty = samples(suite(SensorConfig(faults=(fault,))), TURNING, n=60, speeds=speeds)
    clean = samples(suite(SensorConfig()), TURNING, n=60, speeds=speeds)
    times = np.arange(60) * PERIOD
    inside = (times >= T0) & (times < T0 + DURATION)
    return faulty, clean, inside


def fields(m) -> np.ndarray:
    return np.array(
        [m.t_s, m.x_m, m.y_m, m.z_m, m.theta_rad, m.pitch_rad, m.roll_rad, m.v_sl_mps, m.v_sr_mps]
    )


def assert_unchanged_outside(faulty: list, clean: list, inside: np.ndarray) -> None:
    for f, c, i in zip(faulty, clean, inside):
        if not i:
            np.testing.assert_array_equal(fields(f), fields(c))


def test_gnss_dropout() -> None:
    faulty, clean, inside = with_fault(FaultKind.GNSS_DROPOUT)
    assert_unchanged_outside(faulty, clean, inside)
    for f, c in zip(np.array(faulty)[inside], np.array(clean)[inside]):
        assert all(math.isnan(v) for v in (f.x_m, f.y_m, f.z_m, f.theta_rad))
        assert (f.pitch_rad, f.v_sl_mps) == (c.pitch_rad, c.v_sl_mps)


def test_position_outliers_jump_by_the_magnitude() -> None:
    faulty, clean, inside = with_fault(FaultKind.POSITION_OUTLIER, magnitude=0.5)
    assert_unchanged_outside(faulty, clean, inside)
    for f, c in zip(np.array(faulty)[inside], np.array(clean)[inside]):
        assert math.hypot(f.x_m - c.x_m, f.y_m - c.y_m) == pytest.approx(0.5)
        assert f.theta_rad == c.theta_rad


def test_position_outlier_probability() -> None:
    fault = SensorFault(
        kind="position_outlier", t_start_s=0.0, duration_s=math.inf, magnitude=0.5, probability=0.2
    )
    faulty = samples(suite(SensorConfig(faults=(fault,))), STILL, n=N)
    clean = samples(suite(SensorConfig()), STILL, n=N)
    jumped = np.array(
        [abs(f.x_m - c.x_m) + abs(f.y_m - c.y_m) > 0.1 for f, c in zip(faulty, clean)]
    )
    assert abs(jumped.mean() - 0.2) < 4 * math.sqrt(0.2 * 0.8 / N)


def test_heading_flip() -> None:
    faulty, clean, inside = with_fault(FaultKind.HEADING_FLIP)
    assert_unchanged_outside(faulty, clean, inside)
    for f, c in zip(np.array(faulty)[inside], np.array(clean)[inside]):
        assert abs(wrap_angle(f.theta_rad - c.theta_rad)) == pytest.approx(math.pi)
        assert -math.pi < f.theta_rad <= math.pi


def test_imu_spike() -> None:
    faulty, clean, inside = with_fault(FaultKind.IMU_SPIKE, magnitude=0.2)
    assert_unchanged_outside(faulty, clean, inside)
    signs = []
    for f, c in zip(np.array(faulty)[inside], np.array(clean)[inside]):
        assert abs(f.pitch_rad - c.pitch_rad) == pytest.approx(0.2)
        assert f.roll_rad - c.roll_rad == pytest.approx(f.pitch_rad - c.pitch_rad)
        signs.append(np.sign(f.pitch_rad - c.pitch_rad))
    assert set(signs) == {-1.0, 1.0}


def test_encoder_freeze_holds_the_last_value() -> None:
    fault = SensorFault(kind=FaultKind.ENCODER_FREEZE, t_start_s=T0, duration_s=DURATION)
    frozen, clean = suite(SensorConfig(faults=(fault,))), suite()
    for k in range(60):
        speeds = np.array([0.01 * k, -0.01 * k])  # the true speed keeps changing
        f = frozen.measure(k * PERIOD, TURNING, speeds, PERIOD)
        c = clean.measure(k * PERIOD, TURNING, speeds, PERIOD)
        if k == 19:
            last = c.track_speeds
        if 20 <= k < 30:
            np.testing.assert_array_equal(f.track_speeds, last)
        else:
            np.testing.assert_array_equal(fields(f), fields(c))


@pytest.mark.parametrize(
    "kind, magnitude, expected",
    [
        (FaultKind.TIMESTAMP_REPEAT, 0.0, lambda t: 1.9),  # stuck at the last stamp before
        (FaultKind.TIMESTAMP_OUT_OF_ORDER, 0.35, lambda t: t - 0.35),
        (FaultKind.TIMESTAMP_JUMP, 5.0, lambda t: t + 5.0),
    ],
)
def test_timestamp_faults(kind: FaultKind, magnitude: float, expected) -> None:
    faulty, clean, inside = with_fault(kind, magnitude=magnitude)
    assert_unchanged_outside(faulty, clean, inside)
    for k in np.flatnonzero(inside):
        f, c = faulty[k], clean[k]
        assert f.t_s == pytest.approx(expected(c.t_s))
        np.testing.assert_array_equal(fields(f)[1:], fields(c)[1:])
    if kind is FaultKind.TIMESTAMP_OUT_OF_ORDER:
        assert faulty[20].t_s < faulty[19].t_s  # the stamps go backwards


@pytest.mark.parametrize(
    "kwargs, field",
    [
        ({"kind": "cosmic_ray", "t_start_s": 0.0, "duration_s": 1.0}, "kind"),
        ({"kind": "gnss_dropout", "t_start_s": math.nan, "duration_s": 1.0}, "t_start_s"),
        ({"kind": "gnss_dropout", "t_start_s": 0.0, "duration_s": -1.0}, "duration_s"),
        (
            {"kind": "imu_spike", "t_start_s": 0.0, "duration_s": 1.0, "probability": 1.5},
            "probability",
        ),
    ],
)
def test_bad_fault_raises(kwargs: dict, field: str) -> None:
    with pytest.raises(ValueError, match=field):
        SensorFault(**kwargs)


@pytest.mark.parametrize(
    "kwargs, field",
    [
        ({"rate_hz": 0.0}, "rate_hz"),
        ({"position_sigma_m": -0.01}, "position_sigma_m"),
        ({"encoder_ppr": 0}, "encoder_ppr"),
        ({"faults": ("dropout",)}, "faults"),
    ],
)
def test_bad_config_raises(kwargs: dict, field: str) -> None:
    with pytest.raises(ValueError, match=field):
        SensorConfig(**kwargs)
    with pytest.raises(ValueError, match="rng"):
        SensorSuite(VEHICLE, SensorConfig(), rng=0)
