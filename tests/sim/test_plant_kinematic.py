"""Tests of the kinematic truth plant and its hidden slip law."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.optimize import least_squares

from trackmpc.model.kinematics import ICR, Integrator, discrete_step
from trackmpc.model.slip_map import SlipMap
from trackmpc.model.vehicle import VehicleParams
from trackmpc.sim.base import PlantState
from trackmpc.sim.plant_kinematic import (
    GRAVITY_MPS2,
    HiddenSlipLaw,
    KinematicSlipPlant,
    SoilPatch,
    TrackResistance,
)
from trackmpc.terrain import FlatTerrain, PlaneTerrain

VEHICLE = VehicleParams()
B = VEHICLE.track_gauge_m
L = VEHICLE.contact_length_m


def run(
    plant: KinematicSlipPlant,
    u: tuple[float, float],
    duration_s: float,
    dt_s: float = 0.01,
    pose: tuple[float, float, float] = (0.0, 0.0, 0.0),
) -> PlantState:
    state = plant.initial_state(np.array(pose))
    for _ in range(round(duration_s / dt_s)):
        state = plant.step(state, np.array(u), dt_s).state
    return state


def law_icr(
    law: HiddenSlipLaw,
    v_sl: float,
    v_sr: float,
    vehicle: VehicleParams = VEHICLE,
    pitch: float = 0.0,
    roll: float = 0.0,
    x: float = 0.0,
    y: float = 0.0,
) -> np.ndarray:
    return law.evaluate(
        v_sl, v_sr, pitch_rad=pitch, roll_rad=roll, x_m=x, y_m=y, vehicle=vehicle
    ).icr.as_array()


# ---------------------------------------------------------------- ideal plant = the kinematics
def test_ideal_plant_equals_rk4_kinematics_and_closed_form_circle() -> None:
    plant = KinematicSlipPlant(VEHICLE, FlatTerrain(), HiddenSlipLaw.none())
    u = np.array([0.4, 0.6])
    state = plant.initial_state(np.zeros(3))
    pose = np.zeros(3)
    for _ in range(300):
        step = plant.step(state, u, 0.01)
        state = step.state
        pose = discrete_step(pose, u, ICR.ideal(B), 0.01, integrator=Integrator.RK4)
    np.testing.assert_array_equal(state.pose, pose)
    np.testing.assert_array_equal(step.icr, [B / 2, -B / 2, 0.0])
    # Closed form: circle of radius v_x / omega about (0, R).
    v_x, omega = u.mean(), (u[1] - u[0]) / B
    radius, t = v_x / omega, 3.0
    np.testing.assert_allclose(
        state.pose,
        [radius * math.sin(omega * t), radius * (1 - math.cos(omega * t)), omega * t],
        atol=1e-9,
    )
    assert state.v_x_mps == pytest.approx(v_x) and state.omega_radps == pytest.approx(omega)
    assert state.t_s == pytest.approx(3.0) and state.z_m == 0.0


def test_long_step_is_split_into_substeps() -> None:
    plant = KinematicSlipPlant(VEHICLE, PlaneTerrain(slope_x=0.05), substep_s=0.01)
    u = np.array([0.3, 0.5])
    state = plant.initial_state(np.zeros(3))
    fine = state
    for _ in range(10):
        fine = plant.step(fine, u, 0.01).state
    coarse = plant.step(state, u, 0.1).state
    np.testing.assert_allclose(coarse.pose, fine.pose, atol=1e-12)


def test_terrain_sets_height_and_attitude() -> None:
    terrain = PlaneTerrain(slope_x=0.1, slope_y=0.0, height_m=1.0)
    plant = KinematicSlipPlant(VEHICLE, terrain, HiddenSlipLaw.none())
    state = run(plant, (0.5, 0.5), 2.0)
    assert state.z_m == pytest.approx(1.0 + 0.1 * state.x_m)
    assert state.pitch_rad == pytest.approx(-math.atan(0.1))  # uphill: nose up, negative pitch
    # Eq. 4: on the incline the horizontal speed is cos(pitch) times the body speed.
    assert state.x_m == pytest.approx(2.0 * 0.5 * math.cos(math.atan(0.1)), rel=1e-9)


# ---------------------------------------------------------------- slip effects
def test_slip_makes_the_vehicle_turn_less_than_ideal() -> None:
    u = (0.4, 0.6)
    ideal = run(KinematicSlipPlant(VEHICLE, FlatTerrain(), HiddenSlipLaw.none()), u, 5.0)
    plant = KinematicSlipPlant(VEHICLE, FlatTerrain())
    slipping = run(plant, u, 5.0)
    assert slipping.theta_rad < 0.9 * ideal.theta_rad
    assert slipping.omega_radps < ideal.omega_radps
    icr = plant.step(slipping, np.array(u), 0.01).icr
    assert icr[0] - icr[1] > 1.1 * B  # the effective gauge is wider
    assert icr[0] > B / 2 and icr[1] < -B / 2  # both ICRs moved outward
    assert slipping.v_y_mps < 0  # the pole moved forward: the body side-slips outward


def test_outer_track_icr_moves_more_than_inner() -> None:
    law = HiddenSlipLaw()
    y_l, y_r, _ = law_icr(law, 0.3, 0.6)  # left turn: left track is inner
    assert (-B / 2 - y_r) > (y_l - B / 2) > 0
    y_l, y_r, _ = law_icr(law, 0.6, 0.3)
    assert (y_l - B / 2) > (-B / 2 - y_r) > 0


def test_longitudinal_slip_reduces_straight_line_speed() -> None:
    law = HiddenSlipLaw()
    state = run(KinematicSlipPlant(VEHICLE, FlatTerrain(), law), (0.5, 0.5), 1.0)
    assert state.v_x_mps == pytest.approx(0.5 * (1 - law.slip_ratio_base))
    assert state.x_m == pytest.approx(0.5 * (1 - law.slip_ratio_base))
    # No ICR geometry reproduces v_x < v_s on a straight line: v_x = v for equal track speeds.
    icr = ICR(0.6, -0.5, 0.1)
    assert discrete_step(np.zeros(3), np.array([0.5, 0.5]), icr, 1.0)[0] == pytest.approx(0.5)


def spread_and_slip(
    vehicle: VehicleParams, pitch: float = 0.0, roll: float = 0.0
) -> tuple[float, float]:
    cond = HiddenSlipLaw().evaluate(
        0.4, 0.6, pitch_rad=pitch, roll_rad=roll, x_m=0.0, y_m=0.0, vehicle=vehicle
    )
    return float(cond.icr.spread), cond.slip_ratio


def test_slip_grows_with_payload() -> None:
    results = [spread_and_slip(VEHICLE.with_payload(m)) for m in (0.0, 50.0, 100.0)]
    spreads, ratios = zip(*results)
    assert spreads[0] < spreads[1] < spreads[2]
    assert ratios[0] < ratios[1] < ratios[2]
    assert 0.02 <= ratios[0] and ratios[2] <= 0.08
    # ... and it shows in the trajectory: a loaded vehicle turns less.
    headings = [
        run(KinematicSlipPlant(VEHICLE.with_payload(m), FlatTerrain()), (0.4, 0.6), 2.0).theta_rad
        for m in (0.0, 100.0)
    ]
    assert headings[1] < headings[0]


def test_slip_grows_with_slope() -> None:
    spreads = [spread_and_slip(VEHICLE, roll=r)[0] for r in (0.0, 0.1, 0.2)]
    assert spreads[0] < spreads[1] < spreads[2]
    ratios = [spread_and_slip(VEHICLE, pitch=-p)[1] for p in (0.0, 0.1, 0.2)]  # uphill
    assert ratios[0] < ratios[1] < ratios[2]
    # Through the terrain: driving up a 15 % incline is slower than on the flat.
    flat = run(KinematicSlipPlant(VEHICLE, FlatTerrain()), (0.5, 0.5), 1.0)
    hill = run(KinematicSlipPlant(VEHICLE, PlaneTerrain(slope_x=0.15)), (0.5, 0.5), 1.0)
    assert hill.v_x_mps < flat.v_x_mps


def test_soil_patch_scales_slip_only_inside() -> None:
    patch = SoilPatch(x_min_m=5.0, x_max_m=10.0, y_min_m=-1.0, y_max_m=1.0, scale=2.0)
    law = HiddenSlipLaw(patches=(patch,))
    outside, inside = law_icr(law, 0.4, 0.6, x=0.0), law_icr(law, 0.4, 0.6, x=7.0)
    np.testing.assert_allclose(outside, law_icr(HiddenSlipLaw(), 0.4, 0.6))
    assert inside[0] - B / 2 == pytest.approx(2.0 * (outside[0] - B / 2))
    assert law.evaluate(
        0.5, 0.5, pitch_rad=0, roll_rad=0, x_m=7.0, y_m=0.0, vehicle=VEHICLE
    ).slip_ratio == pytest.approx(2 * law.slip_ratio_base)


def test_pole_moves_with_payload_cog_and_speed() -> None:
    law = HiddenSlipLaw()
    loaded = VEHICLE.with_payload(100.0, (0.3, 0.0, 0.45))
    cog_x = float(loaded.mass_properties().cog_m[0])
    assert law_icr(law, 0.5, 0.5, loaded)[2] == pytest.approx(cog_x)
    slow = law_icr(law, 0.2, 0.3)[2]
    fast = law_icr(law, 0.4, 0.6)[2]  # same rho, four times the lateral acceleration
    assert 0 < slow < fast
    assert law_icr(law, -0.4, -0.6)[2] == pytest.approx(-fast)  # reversing: the pole goes aft


# ---------------------------------------------------------------- outside the Eq. 5 family
def test_law_is_not_reproducible_by_eq5() -> None:
    slip_map = SlipMap(track_gauge_m=B, contact_length_m=L)
    rho = np.linspace(-0.9, 0.9, 37)
    v_sl, v_sr = [], []
    for v_mean in (0.2, 0.4, 0.6):
        v_sl.append(v_mean * (1 + rho))
        v_sr.append(v_mean * (1 - rho))
    v_sl, v_sr = np.concatenate(v_sl), np.concatenate(v_sr)

    def best_fit_rms(target: np.ndarray) -> float:
        def residual(k: np.ndarray) -> np.ndarray:
            return (np.array(slip_map.raw_geometry(k, v_sl, v_sr)) - target).ravel()

        fit = least_squares(residual, np.zeros(6))
        return float(np.sqrt(np.mean(fit.fun**2)))

    # The oracle check can fail: an Eq. 5 target is fitted to round-off.
    k_true = np.array([0.03, 0.05, 0.02, -0.04, 0.01, 0.02])
    assert best_fit_rms(np.array(slip_map.raw_geometry(k_true, v_sl, v_sr))) < 1e-8
    law = HiddenSlipLaw()
    target = np.array([law_icr(law, a, b) for a, b in zip(v_sl, v_sr)]).T
    assert best_fit_rms(target) > 0.02  # > 6 % of B/2 left unexplained


# ---------------------------------------------------------------- physical geometry, finiteness
EXTREME_SPEEDS = [
    (0.0, 0.0),
    (0.5, -0.5),
    (-0.5, 0.5),
    (1e-6, -1e-6),
    (-0.6, -0.6),
    (-0.2, -0.6),
    (5.0, -5.0),
    (5.0, 0.0),
    (0.0, 1e-9),
    (0.6, 0.6),
]


@pytest.mark.parametrize("v_sl, v_sr", EXTREME_SPEEDS)
def test_geometry_stays_physical_for_extreme_inputs(v_sl: float, v_sr: float) -> None:
    patch = SoilPatch(x_min_m=-1.0, x_max_m=1.0, y_min_m=-1.0, y_max_m=1.0, scale=5.0)
    law = HiddenSlipLaw(patches=(patch,))
    heavy = VEHICLE.with_payload(300.0, (0.6, 0.3, 0.5))
    for pitch, roll in [(0.0, 0.0), (0.6, -0.6), (-0.6, 0.6)]:
        cond = law.evaluate(
            v_sl, v_sr, pitch_rad=pitch, roll_rad=roll, x_m=0.0, y_m=0.0, vehicle=heavy
        )
        y_l, y_r, x_c = cond.icr.as_array()
        assert y_l >= B / 2 > 0 > -B / 2 >= y_r
        assert y_l - B / 2 <= law.max_shift_m * 1.31 and -B / 2 - y_r <= law.max_shift_m * 1.31
        assert abs(x_c) < L / 2
        assert 0 <= cond.slip_ratio <= law.max_slip_ratio


@pytest.mark.parametrize("v_sl, v_sr", EXTREME_SPEEDS)
def test_state_stays_finite_for_extreme_inputs(v_sl: float, v_sr: float) -> None:
    plant = KinematicSlipPlant(VEHICLE.with_payload(100.0), PlaneTerrain(slope_x=0.3, slope_y=-0.2))
    state = plant.initial_state(np.array([0.0, 0.0, 1.0]))
    for _ in range(50):
        step = plant.step(state, np.array([v_sl, v_sr]), 0.02)
        state = step.state
        assert state.is_finite() and np.all(np.isfinite(step.load_torque_nm))
    at_rest = v_sl == 0 and v_sr == 0
    assert np.all(np.isnan(step.icr)) == at_rest


# ---------------------------------------------------------------- load torque
def test_load_torque_closed_forms() -> None:
    res = TrackResistance()
    r = VEHICLE.sprocket_radius_m
    weight = VEHICLE.mass_kg * GRAVITY_MPS2
    # At rest on an incline the drives hold the grade force: m g sin(beta) r / 2 each.
    plant = KinematicSlipPlant(VEHICLE, PlaneTerrain(slope_x=0.2), HiddenSlipLaw.none())
    step = plant.step(plant.initial_state(np.zeros(3)), np.zeros(2), 0.01)
    np.testing.assert_allclose(step.load_torque_nm, weight * math.sin(math.atan(0.2)) * r / 2)
    # Straight on the flat: rolling resistance f m g r / 2 each (tanh(v/v0) = 1 to 1e-8).
    plant = KinematicSlipPlant(VEHICLE, FlatTerrain(), HiddenSlipLaw.none())
    step = plant.step(plant.initial_state(np.zeros(3)), np.array([0.5, 0.5]), 0.01)
    np.testing.assert_allclose(
        step.load_torque_nm, res.rolling_resistance * weight * r / 2, rtol=1e-7
    )
    # Pivot turn: Nikitin at R = 0 (capped at mu_max), moment mu N L / 4 split over the gauge.
    step = plant.step(plant.initial_state(np.zeros(3)), np.array([-0.5, 0.5]), 0.01)
    rolling = res.rolling_resistance * weight * r / 2
    turning = res.max_turning_resistance * weight * L / 4 / B * r
    np.testing.assert_allclose(
        step.load_torque_nm, [-rolling - turning, rolling + turning], rtol=1e-3
    )


# ---------------------------------------------------------------- validation
@pytest.mark.parametrize(
    "kwargs, field",
    [
        ({"turning_ratio_scale": 0.0}, "turning_ratio_scale"),
        ({"base_shift_m": -0.1}, "base_shift_m"),
        ({"outer_track_asymmetry": 1.0}, "outer_track_asymmetry"),
        ({"max_pole_fraction": 0.5}, "max_pole_fraction"),
        ({"max_slip_ratio": math.nan}, "max_slip_ratio"),
        ({"patches": ("soft",)}, "patches"),
    ],
)
def test_bad_law_parameters_raise(kwargs: dict, field: str) -> None:
    with pytest.raises(ValueError, match=field):
        HiddenSlipLaw(**kwargs)


def test_bad_plant_and_patch_parameters_raise() -> None:
    with pytest.raises(ValueError, match="substep_s"):
        KinematicSlipPlant(VEHICLE, FlatTerrain(), substep_s=0.02)
    with pytest.raises(ValueError, match="x_max_m"):
        SoilPatch(x_min_m=1.0, x_max_m=0.0, y_min_m=0.0, y_max_m=1.0, scale=1.0)
    with pytest.raises(ValueError, match="scale"):
        SoilPatch(x_min_m=0.0, x_max_m=1.0, y_min_m=0.0, y_max_m=1.0, scale=0.0)
    plant = KinematicSlipPlant(VEHICLE, FlatTerrain())
    with pytest.raises(ValueError, match="dt_s"):
        plant.step(plant.initial_state(np.zeros(3)), np.zeros(2), 0.0)
