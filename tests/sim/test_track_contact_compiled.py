"""The compiled sub-step kernel against the NumPy kernel (two implementations of one model).

The NumPy kernel is itself checked against a per-element reference in test_plant_dynamic.py;
here every branch of the contact model (linear pressure law and triangular law, homogeneous and
patchy soil, both shear-displacement forms, attitude re-reads inside a step) must give the same
plant step to rounding, and a closed-loop run on the compiled kernel must be deterministic.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from trackmpc.errors import ScenarioError
from trackmpc.model.vehicle import VehicleParams
from trackmpc.scenario.run import prepare, run_setup
from trackmpc.sim.base import PlantState
from trackmpc.sim.plant_dynamic import DynamicPlant, DynamicPlantConfig, PlantKernel
from trackmpc.sim.soil import SoilVariation, soil_preset
from trackmpc.terrain import PlaneTerrain, RandomTerrain

SOIL = soil_preset("compacted_orchard")
TERRAIN = PlaneTerrain(slope_x=0.03, slope_y=-0.04)


def _pair(
    config: DynamicPlantConfig, payload=(50.0, (0.1, -0.05, 0.45)), variation=None, terrain=TERRAIN
):
    vehicle = VehicleParams().with_payload(*payload)
    numpy_plant = DynamicPlant(vehicle, terrain, SOIL, config, variation)
    compiled = DynamicPlant(
        vehicle, terrain, SOIL, replace(config, kernel=PlantKernel.COMPILED), variation
    )
    return numpy_plant, compiled


def _random_states(rng, n):
    for _ in range(n):
        yield (
            PlantState(
                x_m=rng.uniform(-4, 4),
                y_m=rng.uniform(-4, 4),
                theta_rad=rng.uniform(-3, 3),
                v_x_mps=rng.uniform(-0.6, 0.6),
                v_y_mps=rng.uniform(-0.05, 0.05),
                omega_radps=rng.uniform(-0.9, 0.9),
            ),
            rng.uniform(-0.6, 0.6, size=2),
        )


def _assert_steps_agree(numpy_plant, compiled, state, speeds, dt_s):
    # the same start (velocities included) for both kernels
    start = replace(
        numpy_plant.initial_state([state.x_m, state.y_m, state.theta_rad]),
        v_x_mps=state.v_x_mps,
        v_y_mps=state.v_y_mps,
        omega_radps=state.omega_radps,
    )
    a = numpy_plant.step(start, speeds, dt_s)
    b = compiled.step(start, speeds, dt_s)
    for name in ("x_m", "y_m", "z_m", "theta_rad", "pitch_rad", "roll_rad"):
        assert getattr(b.state, name) == pytest.approx(getattr(a.state, name), abs=1e-11), name
    for name in ("v_x_mps", "v_y_mps", "omega_radps"):
        assert getattr(b.state, name) == pytest.approx(getattr(a.state, name), abs=1e-10), name
    assert b.load_torque_nm == pytest.approx(a.load_torque_nm, rel=1e-9, abs=1e-8)


@pytest.mark.parametrize("mode", ["integrated", "local"])
def test_compiled_kernel_matches_numpy_on_homogeneous_soil(mode):
    numpy_plant, compiled = _pair(DynamicPlantConfig(shear_displacement=mode))
    rng = np.random.default_rng(1)
    for state, speeds in _random_states(rng, 25):
        _assert_steps_agree(numpy_plant, compiled, state, speeds, 0.02)


def test_compiled_kernel_matches_numpy_on_patchy_soil_with_attitude_rereads():
    # dt 0.1 s with a terrain read every 20 ms: five compiled chunks per step, soil re-read
    variation = SoilVariation(sigma=0.5, correlation_length_m=0.8, seed=4)
    terrain = RandomTerrain(amplitude_m=0.05, correlation_length_m=1.5, seed=12, extent_m=30.0)
    numpy_plant, compiled = _pair(DynamicPlantConfig(), variation=variation, terrain=terrain)
    rng = np.random.default_rng(2)
    for state, speeds in _random_states(rng, 15):
        _assert_steps_agree(numpy_plant, compiled, state, speeds, 0.1)
    # a step that is not a whole number of attitude periods (the last chunk is shorter)
    state, speeds = next(_random_states(rng, 1))
    _assert_steps_agree(numpy_plant, compiled, state, speeds, 0.05)


def test_compiled_kernel_matches_numpy_beyond_the_kern():
    # CoG far forward, braking downhill: |e| > L/6, the triangular pressure law
    numpy_plant, compiled = _pair(
        DynamicPlantConfig(elements_per_track=16),
        payload=(100.0, (0.5, 0.0, 0.45)),
        terrain=PlaneTerrain(slope_x=-0.3),
    )
    state = PlantState(v_x_mps=0.4, v_y_mps=0.02, omega_radps=0.3)
    _assert_steps_agree(numpy_plant, compiled, state, np.array([0.1, 0.0]), 0.02)


def test_closed_loop_on_the_compiled_kernel_is_deterministic_and_close_to_numpy():
    _, setup = prepare("field-50kg", duration_s=6.0, overrides={"plant": {"kernel": "compiled"}})
    assert setup.plant.config.kernel is PlantKernel.COMPILED
    a = run_setup(setup, "conventional").log
    b = run_setup(setup, "conventional").log
    for name in ("true_x_m", "true_y_m", "true_theta_rad", "cmd_v_sl_mps", "cmd_v_sr_mps"):
        assert np.array_equal(a.columns[name], b.columns[name]), name
    _, reference = prepare("field-50kg", duration_s=6.0)
    c = run_setup(reference, "conventional").log
    # the kernels differ by rounding only: after 6 s of closed loop the paths agree to < 1 mm
    gap = np.hypot(
        a.columns["true_x_m"] - c.columns["true_x_m"], a.columns["true_y_m"] - c.columns["true_y_m"]
    )
    assert float(np.max(gap)) < 1e-3


def test_kernel_is_rejected_for_the_kinematic_plant():
    with pytest.raises(ScenarioError, match="plant.kernel"):
        prepare("paper-sim", overrides={"plant": {"kernel": "compiled"}})


def test_unknown_kernel_names_the_allowed_ones():
    with pytest.raises(Exception, match="numpy"):
        prepare("field-50kg", overrides={"plant": {"kernel": "fortran"}})


def test_compiled_plants_in_threads_do_not_share_buffers():
    """Each plant binds its own buffers (a Dask worker may step several plants in threads)."""
    from concurrent.futures import ThreadPoolExecutor

    def drive(speeds):
        _, plant = _pair(DynamicPlantConfig())
        state = plant.initial_state(np.zeros(3))
        for _ in range(40):
            state = plant.step(state, np.array(speeds), 0.02).state
        return state

    cases = [(0.3, 0.5), (0.5, 0.2), (-0.2, 0.4), (0.4, 0.4)]
    alone = [drive(c) for c in cases]
    with ThreadPoolExecutor(max_workers=4) as pool:
        together = list(pool.map(drive, cases))
    assert together == alone


@pytest.mark.parametrize(
    "state",
    [
        # a high payload far forward, driving down a 0.6 rad slope with the tracks stopped: the
        # eccentricity beyond the 0.45 L clamp of the triangular law
        (1.0, 0.0, 0.2, 0.0, 0.0, 0.6, 0.0),
        # pitch at and past 90 deg: weight <= 0 (the guard of the eccentricity)
        (0.3, 0.01, 0.1, 0.3, 0.4, math.pi / 2, 0.0),
        (0.3, 0.01, 0.1, 0.3, 0.4, math.pi / 2 + 0.2, 0.1),
    ],
)
def test_kernels_agree_at_the_clamp_and_without_weight(state):
    """Both sub-step loops from the same state, outside what a plane terrain can produce."""
    from trackmpc.sim.track_contact import make_kernels
    from trackmpc.sim.track_contact_compiled import make_compiled_advance

    u, w, om, vs_l, vs_r, beta, gamma = state
    variation = SoilVariation(sigma=0.5, correlation_length_m=0.8, seed=4)
    for var in (None, variation):
        plant, _ = _pair(DynamicPlantConfig(), payload=(100.0, (0.5, 0.0, 0.8)), variation=var)
        _, _, numpy_advance, soil_at = make_kernels(plant)
        compiled_advance = make_compiled_advance(plant, soil_at)
        args = (0.5, -0.2, 0.0, 0.3, beta, gamma, u, w, om, vs_l, vs_r, 0.002, 10, 10)
        a, b = np.array(numpy_advance(*args)), np.array(compiled_advance(*args))
        assert np.all(np.isfinite(a)) and np.all(np.isfinite(b))
        assert b == pytest.approx(a, rel=1e-9, abs=1e-9)
