"""Tests of the track drive models."""

from __future__ import annotations

import math

import numpy as np
import pytest

from trackmpc.model.vehicle import VehicleParams
from trackmpc.sim.actuators import (
    ActuatorConfig,
    ActuatorModel,
    TrackActuators,
    back_emf_si,
    derived_gear_ratio,
)

VEHICLE = VehicleParams()
R = VEHICLE.sprocket_radius_m


def response(
    actuators: TrackActuators,
    command: tuple[float, float],
    duration_s: float,
    dt_s: float,
    load: tuple[float, float] = (0.0, 0.0),
) -> tuple[np.ndarray, np.ndarray]:
    """Times (end of each step) and speeds (steps, 2) for a constant command and load."""
    n = round(duration_s / dt_s)
    speeds = np.array([actuators.step(np.array(command), np.array(load), dt_s) for _ in range(n)])
    return dt_s * np.arange(1, n + 1), speeds


# ---------------------------------------------------------------- first-order lag
@pytest.mark.parametrize("dt_s", [0.002, 0.005, 0.01])
def test_first_order_step_matches_closed_form(dt_s: float) -> None:
    tau = 0.15
    act = TrackActuators(VEHICLE, ActuatorConfig(time_constant_s=tau, transport_delay_s=0.0))
    t, v = response(act, (0.3, -0.2), 1.0, dt_s)
    np.testing.assert_allclose(v, np.outer(1 - np.exp(-t / tau), [0.3, -0.2]), atol=1e-12)


@pytest.mark.parametrize("dt_s", [0.001, 0.002, 0.003, 0.01])
def test_transport_delay_shifts_the_response(dt_s: float) -> None:
    tau, delay = 0.15, 0.005
    act = TrackActuators(VEHICLE, ActuatorConfig(time_constant_s=tau, transport_delay_s=delay))
    t, v = response(act, (0.3, 0.3), 0.5, dt_s)
    expected = 0.3 * (1 - np.exp(-np.maximum(t - delay, 0.0) / tau))
    np.testing.assert_allclose(v[:, 0], expected, atol=1e-12)
    assert np.all(v[t <= delay + 1e-12] == 0.0)


def test_delay_applies_each_command_after_the_delay() -> None:
    act = TrackActuators(VEHICLE, ActuatorConfig(transport_delay_s=0.02))
    act.step(np.array([0.3, 0.3]), np.zeros(2), 0.01)
    act.step(np.zeros(2), np.zeros(2), 0.01)  # 0.3 was applied from t = 0.02 only
    np.testing.assert_array_equal(act.speeds_mps, 0.0)
    v = act.step(np.zeros(2), np.zeros(2), 0.01)  # 0.3 acts over [0.02, 0.03]
    np.testing.assert_allclose(v, 0.3 * (1 - math.exp(-0.01 / 0.15)), rtol=1e-12)


def test_torque_limit_caps_acceleration() -> None:
    act = TrackActuators(VEHICLE, ActuatorConfig(transport_delay_s=0.0))
    t, v = response(act, (2.0, 2.0), 0.1, 0.01, load=(10.0, 10.0))
    accel = R * (VEHICLE.rated_torque_nm - 10.0) / act.inertia_kgm2  # (T_max - T_load)/J_eff
    np.testing.assert_allclose(v[:, 0], accel * t, rtol=1e-12)
    np.testing.assert_allclose(act.torque_nm, VEHICLE.rated_torque_nm)


def test_load_above_rated_torque_decelerates_the_track() -> None:
    act = TrackActuators(VEHICLE, ActuatorConfig(transport_delay_s=0.0))
    act.reset((0.4, 0.4))
    t, v = response(act, (0.5, 0.5), 0.05, 0.01, load=(80.0, 60.0))
    decel = R * (VEHICLE.rated_torque_nm - 80.0) / act.inertia_kgm2
    np.testing.assert_allclose(v[:, 0], 0.4 + decel * t, rtol=1e-12)
    np.testing.assert_allclose(v[:, 1], 0.4, rtol=1e-12)  # load = rated: cannot accelerate


@pytest.mark.parametrize("model", list(ActuatorModel))
def test_power_limit_caps_speed_times_torque(model: ActuatorModel) -> None:
    act = TrackActuators(VEHICLE, ActuatorConfig(model=model, transport_delay_s=0.0))
    load = np.array([50.0, 40.0])
    curve = VEHICLE.max_power_w * R / load  # v at which P_max / w = T_load
    before = act.speeds_mps
    speeds = []
    for _ in range(1000):
        after = act.step(np.array([6.0, 6.0]), load, 0.005)
        power = act.torque_nm * 0.5 * (before + after) / R
        assert np.all(np.abs(power) <= VEHICLE.max_power_w * 1.01)
        speeds.append(after)
        before = after
    speeds = np.array(speeds)
    assert np.all(np.diff(speeds, axis=0) >= 0) and np.all(speeds < curve)
    if model is ActuatorModel.DC_MOTOR:
        # The 48 V supply caps the speed first: back-EMF at the wheel n K_e w <= V.
        w_max = VEHICLE.motor_rated_voltage_v / (act.gear_ratio * back_emf_si(VEHICLE))
        assert np.all(speeds < w_max * R)
        return
    # On the constant-power curve the drive can just hold the load: the speed stays put.
    act.reset(curve)
    _, held = response(act, (6.0, 6.0), 0.5, 0.005, load=tuple(load))
    np.testing.assert_allclose(held, np.tile(curve, (100, 1)), rtol=1e-9)
    np.testing.assert_allclose(act.torque_nm * curve / R, VEHICLE.max_power_w, rtol=1e-9)


# ---------------------------------------------------------------- DC motor
def test_gear_ratio_derivation_meets_the_rated_point() -> None:
    n = derived_gear_ratio(VEHICLE)
    w_rated = VEHICLE.max_power_w / VEHICLE.rated_torque_nm
    current = VEHICLE.rated_torque_nm / (n * VEHICLE.motor_torque_constant_nm_per_a)
    volts = VEHICLE.motor_resistance_ohm * current + back_emf_si(VEHICLE) * n * w_rated
    assert volts == pytest.approx(VEHICLE.motor_rated_voltage_v, rel=1e-12)
    assert 7.5 < n < 8.5
    assert back_emf_si(VEHICLE) == pytest.approx(23.5 / (1000 * 2 * math.pi / 60))


@pytest.mark.parametrize("dt_s", [0.002, 0.005, 0.01])
def test_dc_motor_reaches_command_with_configured_time_constant(dt_s: float) -> None:
    tau = 0.15
    act = TrackActuators(
        VEHICLE, ActuatorConfig(model="dc_motor", time_constant_s=tau, transport_delay_s=0.0)
    )
    t, v = response(act, (0.5, -0.3), 1.5, dt_s, load=(15.0, -15.0))
    rise = np.interp(0.632, v[:, 0] / 0.5, t)
    assert 0.7 * tau < rise < 1.4 * tau
    np.testing.assert_allclose(v[-1], [0.5, -0.3], rtol=2e-3)  # integral action removes the load
    assert np.max(v[:, 0]) < 0.5 * 1.05  # essentially no overshoot


def test_dc_motor_respects_torque_and_current_limits() -> None:
    act = TrackActuators(VEHICLE, ActuatorConfig(model="dc_motor", transport_delay_s=0.0))
    i_max = VEHICLE.rated_torque_nm / (act.gear_ratio * VEHICLE.motor_torque_constant_nm_per_a)
    act.reset((0.4, 0.4))
    speeds = []
    for _ in range(100):
        speeds.append(act.step(np.array([0.6, 2.0]), np.array([80.0, 0.0]), 0.005))
        assert np.all(np.abs(act.current_a) <= i_max * (1 + 1e-9))
        assert np.all(np.abs(act.torque_nm) <= VEHICLE.rated_torque_nm * (1 + 1e-9))
    speeds = np.array(speeds)
    assert np.all(np.diff(speeds[:, 0]) < 0)  # load above rated: the track slows down
    max_accel = R * VEHICLE.rated_torque_nm / act.inertia_kgm2
    assert np.all(np.diff(speeds[:, 1]) <= max_accel * 0.005 * (1 + 1e-9))


# ---------------------------------------------------------------- robustness and validation
@pytest.mark.parametrize("model", list(ActuatorModel))
def test_non_finite_inputs_are_treated_as_zero(model: ActuatorModel) -> None:
    act = TrackActuators(VEHICLE, ActuatorConfig(model=model))
    act.reset((0.3, 0.3))
    for _ in range(300):
        v = act.step(np.array([math.nan, math.inf]), np.array([math.nan, -math.inf]), 0.01)
        assert np.all(np.isfinite(v))
    np.testing.assert_allclose(v, 0.0, atol=1e-4)


def test_reset_holds_the_initial_speed() -> None:
    for model in ActuatorModel:
        act = TrackActuators(VEHICLE, ActuatorConfig(model=model))
        act.reset((0.2, -0.1))
        _, v = response(act, (0.2, -0.1), 0.5, 0.01)
        np.testing.assert_allclose(v, np.tile([0.2, -0.1], (50, 1)), atol=1e-9)


def test_payload_increases_inertia() -> None:
    light = TrackActuators(VEHICLE)
    heavy = TrackActuators(VEHICLE.with_payload(100.0))
    assert heavy.inertia_kgm2 - light.inertia_kgm2 == pytest.approx(0.5 * 100.0 * R * R)


@pytest.mark.parametrize(
    "kwargs, field",
    [
        ({"time_constant_s": 0.0}, "time_constant_s"),
        ({"transport_delay_s": -0.001}, "transport_delay_s"),
        ({"rated_torque_nm": math.nan}, "rated_torque_nm"),
        ({"gear_ratio": -2.0}, "gear_ratio"),
        ({"model": "hydraulic"}, "model"),
    ],
)
def test_bad_config_raises(kwargs: dict, field: str) -> None:
    with pytest.raises(ValueError, match=field):
        ActuatorConfig(**kwargs)


def test_bad_step_and_unreachable_rated_point_raise() -> None:
    with pytest.raises(ValueError, match="dt_s"):
        TrackActuators(VEHICLE).step(np.zeros(2), np.zeros(2), 0.0)
    with pytest.raises(ValueError, match="not reachable"):
        derived_gear_ratio(VEHICLE, supply_voltage_v=1.0)


# ---------------------------------------------------------------- drive imperfections
def test_command_shaping_is_quantise_then_dead_band_then_gain() -> None:
    cfg = ActuatorConfig(command_quantum_mps=0.01, dead_band_mps=0.03, gain_mismatch=(0.02, -0.03))
    act = TrackActuators(VEHICLE, cfg)
    # 0.0249 -> 0.02 (quantum) -> 0 (dead-band); 0.456 -> 0.46 -> 0.46 * 0.97
    assert act.drive_reference((0.0249, 0.456)).tolist() == [0.0, 0.46 * 0.97]
    # 0.0351 -> 0.04 survives the dead-band; -0.3449 -> -0.34
    np.testing.assert_array_equal(
        act.drive_reference((0.0351, -0.3449)), np.array([0.04 * 1.02, -0.34 * 0.97])
    )
    # non-finite commands are 0, as before the shaping
    assert act.drive_reference((math.nan, math.inf)).tolist() == [0.0, 0.0]


def test_defaults_leave_commands_untouched() -> None:
    act = TrackActuators(VEHICLE, ActuatorConfig())
    u = np.array([0.0123456789, -0.5])
    assert act.drive_reference(u).tolist() == u.tolist()


def test_gain_mismatch_scales_the_steady_speed_exactly() -> None:
    act = TrackActuators(
        VEHICLE, ActuatorConfig(gain_mismatch=(0.05, -0.02), transport_delay_s=0.0)
    )
    _, v = response(act, (0.4, 0.4), 5.0, 0.02)
    np.testing.assert_allclose(v[-1], [0.42, 0.392], rtol=1e-9)


def test_dead_band_holds_a_slow_command_at_rest() -> None:
    act = TrackActuators(VEHICLE, ActuatorConfig(dead_band_mps=0.044))
    _, v = response(act, (0.04, 0.05), 4.0, 0.02)
    assert v[-1, 0] == 0.0 and v[-1, 1] == pytest.approx(0.05, rel=1e-9)


def test_chordal_ripple_on_the_track_not_on_the_sprocket() -> None:
    a, z = 0.025, 10
    act = TrackActuators(
        VEHICLE,
        ActuatorConfig(
            ripple_amplitude=a, sprocket_teeth=z, ripple_phase_rad=(0.0, 1.0), transport_delay_s=0.0
        ),
    )
    ratios, angle = [], np.zeros(2)
    for _ in range(400):
        before = act.sprocket_speeds_mps / R
        act.step(np.array([0.3, 0.3]), np.zeros(2), 0.01)
        angle = angle + 0.5 * 0.01 * (before + act.sprocket_speeds_mps / R)
        ratios.append(act.speeds_mps / act.sprocket_speeds_mps - 1.0)
        np.testing.assert_allclose(
            ratios[-1], a * np.sin(z * angle + np.array([0.0, 1.0])), atol=1e-12
        )
    assert np.max(np.abs(ratios)) == pytest.approx(a, rel=0.02)  # the amplitude is reached
    # Shigley's chordal speed variation for z = 10 is 4.9 % peak to peak: a = 2.5 %
    variation = math.pi / z * (1 / math.sin(math.pi / z) - 1 / math.tan(math.pi / z))
    assert variation / 2 == pytest.approx(0.025, abs=0.001)


@pytest.mark.parametrize(
    "field,value",
    [
        ("dead_band_mps", -0.01),
        ("gain_mismatch", (0.5, 0.0)),
        ("ripple_amplitude", 0.3),
        ("sprocket_teeth", 2),
        ("command_quantum_mps", -1.0),
    ],
)
def test_drive_imperfections_are_validated(field, value) -> None:
    with pytest.raises(ValueError, match=f"ActuatorConfig.{field}"):
        ActuatorConfig(**{field: value})
