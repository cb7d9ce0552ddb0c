"""The closed loop: plant -> sensors -> Measurement -> controller -> Command -> actuators -> plant.

Timing (per control period Ts = 0.1 s, Table 1):

1. at t_k the sensors sample the true state (GNSS/IMU at 10 Hz; encoders count the pulses of
   the last period) and the controller computes a command from that Measurement only;
2. the command goes to the actuators (motor velocity loops with lag, delay and torque/power
   limits), which are coupled to the plant every ``COUPLING_S`` (20 ms): the actuators get the
   plant's load torque and give the actual track speeds; the plant integrates internally at its
   own rate (kinematic: RK4 at 100 Hz; dynamic: 500 Hz).

The controller never sees the plant.  Randomness (sensor noise) comes from a NumPy generator
seeded by ``SeedSequence(scenario seed)``; the same scenario and seed give the same log.
A controller exception or a non-finite plant state ends the run with ``end_reason`` recorded in
the log's metadata; what was simulated until then is kept.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Callable
from dataclasses import replace
from typing import Any

import numpy as np

from trackmpc import __version__
from trackmpc.control.controller import ControllerConfig, TrackingController
from trackmpc.interfaces import Command, Measurement
from trackmpc.scenario import Scenario, SimulationSetup, build, load_scenario
from trackmpc.sim.actuators import TrackActuators
from trackmpc.sim.base import PlantState
from trackmpc.sim.runlog import RunLog
from trackmpc.sim.sensors import SensorSuite

__all__ = ["simulate", "simulate_setup"]

_LOG = logging.getLogger(__name__)

#: Actuator <-> plant coupling period (s): 50 Hz, 7x faster than the 0.15 s motor lag; the
#: plants integrate internally at their own, finer rate.
COUPLING_S = 0.02


def simulate(scenario: Scenario | str, variant: str | None = None, seed: int | None = None,
             controller: ControllerConfig | None = None,
             progress: Callable[[float], None] | None = None,
             duration_s: float | None = None) -> RunLog:
    """Run one scenario in closed loop and return its :class:`RunLog`.

    Parameters
    ----------
    scenario : Scenario or str
        A loaded scenario, a built-in name or a YAML path.
    variant : str, optional
        Controller preset to use instead of the scenario's (its other controller overrides,
        such as limits, stay).
    seed : int, optional
        Noise seed instead of the scenario's.
    controller : ControllerConfig, optional
        A complete controller configuration (overrides ``variant``).
    progress : callable, optional
        Called with the completed fraction (0..1) every simulated second.
    duration_s : float, optional
        Shorter (or longer) run than the scenario's.
    """
    sc = load_scenario(scenario) if isinstance(scenario, str) else scenario
    overrides: dict[str, Any] = {}
    if variant is not None:
        overrides["controller"] = {"variant": variant}
    if seed is not None:
        overrides["seed"] = int(seed)
    if duration_s is not None:
        overrides["duration_s"] = float(duration_s)
    if overrides:
        sc = sc.with_overrides(overrides)
    setup = build(sc)
    if controller is not None:
        setup = replace(setup, controller=controller)
    return simulate_setup(setup, progress)


def _row(t: float, state: PlantState, speeds: np.ndarray, icr: np.ndarray, m: Measurement,
         ref: Any, cmd: Command) -> dict[str, Any]:
    return {
        "t_s": t, "true_x_m": state.x_m, "true_y_m": state.y_m, "true_z_m": state.z_m,
        "true_theta_rad": state.theta_rad, "true_pitch_rad": state.pitch_rad,
        "true_roll_rad": state.roll_rad, "true_vx_mps": state.v_x_mps,
        "true_vy_mps": state.v_y_mps, "true_omega_radps": state.omega_radps,
        "true_v_sl_mps": speeds[0], "true_v_sr_mps": speeds[1],
        "true_yl_m": icr[0], "true_yr_m": icr[1], "true_xc_m": icr[2],
        "meas_t_s": m.t_s, "meas_x_m": m.x_m, "meas_y_m": m.y_m, "meas_theta_rad": m.theta_rad,
        "meas_pitch_rad": m.pitch_rad, "meas_roll_rad": m.roll_rad,
        "meas_v_sl_mps": m.v_sl_mps, "meas_v_sr_mps": m.v_sr_mps,
        "ref_t_s": float(ref.t_s), "ref_s_m": float(ref.s_m), "ref_x_m": float(ref.x_m),
        "ref_y_m": float(ref.y_m), "ref_z_m": float(ref.z_m),
        "ref_theta_rad": float(ref.theta_rad), "ref_curvature_per_m": float(ref.curvature_per_m),
        "ref_speed_mps": float(ref.speed_mps), "ref_pitch_rad": float(ref.pitch_rad),
        "ref_roll_rad": float(ref.roll_rad),
        "ctrl_ref_t_s": cmd.reference_time_s,
        "cmd_v_sl_mps": cmd.v_sl_mps, "cmd_v_sr_mps": cmd.v_sr_mps, "status": cmd.status.value,
        "faults": ";".join(cmd.faults), "solve_ms": cmd.solve_time_ms, "step_ms": cmd.step_time_ms,
        "iterations": cmd.iterations, "slack": cmd.slack, "deadline_missed": cmd.deadline_missed,
        **{f"k{i + 1}": float(cmd.slip_k[i]) for i in range(6)},
        "est_yl_m": cmd.icr[0], "est_yr_m": cmd.icr[1], "est_xc_m": cmd.icr[2],
    }


def _metadata(setup: SimulationSetup) -> dict[str, Any]:
    sc = setup.scenario
    lim = setup.controller.ocp.limits
    return {
        "scenario": sc.name, "variant": setup.controller.name, "seed": sc.seed,
        "trackmpc_version": __version__, "duration_s": setup.duration_s,
        "plant": sc.plant.model, "payload_kg": sc.payload.mass_kg,
        "max_speed_mps": lim.max_speed_mps, "max_increment_mps": lim.max_increment_mps,
        "period_s": setup.controller.period_s,
        "deadline_ms": 1e3 * (setup.controller.deadline_s if setup.controller.deadline_s
                              is not None else setup.controller.period_s),
        "spec": sc.model_dump(mode="json"),
    }


def simulate_setup(setup: SimulationSetup, progress: Callable[[float], None] | None = None,
                   solve_observer: Callable[..., None] | None = None,
                   controller_factory: Callable[[SimulationSetup], TrackingController]
                   | None = None) -> RunLog:
    """Run a built :class:`~trackmpc.scenario.SimulationSetup` (see :func:`simulate`).

    ``solve_observer`` is passed to the controller (see ``TrackingController``);
    ``controller_factory(setup)`` builds the controller instead (for example one that injects
    faults, :mod:`trackmpc.reliability`).
    """
    period = setup.controller.period_s
    n_steps = int(math.floor(setup.duration_s / period + 1e-9))
    n_couple = max(1, int(round(period / COUPLING_S)))
    dt = period / n_couple
    rng = np.random.default_rng(np.random.SeedSequence(setup.scenario.seed))
    sensors = SensorSuite(setup.vehicle, setup.sensors, rng)
    actuators = TrackActuators(setup.vehicle, setup.actuators)
    actuators.reset()
    plant = setup.plant
    state = plant.initial_state(np.array(setup.start_pose))
    if controller_factory is not None:
        controller = controller_factory(setup)
    else:
        controller = TrackingController(setup.controller_vehicle, setup.controller,
                                        setup.reference, solve_observer=solve_observer)
    load = np.zeros(2)
    icr = np.full(3, np.nan)
    share = _inertia_share(plant, actuators)
    rows: list[dict[str, Any]] = []
    meta = _metadata(setup)
    end_reason = "completed"
    for k in range(n_steps):
        t = k * period
        speeds = actuators.speeds_mps
        measurement = sensors.measure(t, state, speeds, period)
        # Deviations are measured against the reference at the same time (the paper's metric),
        # whatever clock the controller tracks internally (it may re-sync after a fault).
        ref = setup.reference.sample(setup.reference.start_time_s + t)
        try:
            command = controller.step(measurement)
        except Exception as exc:  # noqa: BLE001 - record why the run ended, keep the log
            end_reason = f"controller raised {type(exc).__name__}: {exc}"
            _LOG.error("run %s ended at t = %.1f s: %s", setup.scenario.name, t, end_reason)
            break
        rows.append(_row(t, state, speeds, icr, measurement, ref, command))
        state, load, icr, failure = _advance(plant, state, actuators, sensors, command, load, icr,
                                             dt, n_couple, share)
        if failure:
            end_reason = failure
            _LOG.error("run %s ended at t = %.1f s: %s", setup.scenario.name, t, failure)
            break
        if progress is not None and k % 10 == 9:
            progress((k + 1) / n_steps)
    meta["end_reason"] = end_reason
    meta["steps"] = len(rows)
    if not rows:
        raise RuntimeError(f"run {setup.scenario.name} produced no step: {end_reason}")
    return RunLog.from_rows(rows, meta)


def _track_ground_speeds(state: PlantState, half_gauge_m: float) -> np.ndarray:
    """Ground speed of the body at the left/right track centre lines (m/s)."""
    return np.array([state.v_x_mps - state.omega_radps * half_gauge_m,
                     state.v_x_mps + state.omega_radps * half_gauge_m])


def _inertia_share(plant: Any, actuators: TrackActuators) -> float:
    """(m/2) r (kg m) for a plant that integrates the vehicle's inertia itself, else 0.

    The actuator model carries half the vehicle mass in its inertia (the track is tied to the
    vehicle through the soil).  A plant that integrates the vehicle's inertia (the dynamic plant)
    returns a sprocket torque that includes that same inertial force; passing it on would count
    the vehicle mass twice and, on stiff soils (heavy clay: K = 6 mm, c = 69 kPa), makes the
    explicit 50 Hz coupling drive a saturated track backwards.  :func:`_resistive_load` removes
    ``(m/2) a_track r``, leaving rolling, grade and turning resistance.
    """
    if not getattr(plant, "models_inertia", False):
        return 0.0
    vehicle = actuators.vehicle
    return 0.5 * vehicle.mass_properties().mass_kg * vehicle.sprocket_radius_m


def _resistive_load(before: PlantState, after: PlantState, load: np.ndarray, share: float,
                    half_gauge_m: float, dt: float) -> np.ndarray:
    """The load torque the actuators must see: the plant's sprocket torque less the inertia
    share (see :func:`_inertia_share`)."""
    if share == 0.0:
        return load
    accel = (_track_ground_speeds(after, half_gauge_m)
             - _track_ground_speeds(before, half_gauge_m)) / dt
    return load - share * accel


def _advance(plant: Any, state: PlantState, actuators: TrackActuators, sensors: SensorSuite,
             command: Command, load: np.ndarray, icr: np.ndarray, dt: float, n: int,
             share: float) -> tuple[PlantState, np.ndarray, np.ndarray, str | None]:
    """One control period of actuator and plant coupling; returns a failure reason or None."""
    u = command.u
    half = 0.5 * actuators.vehicle.track_gauge_m
    for _ in range(n):
        speeds = actuators.step(u, load, dt)
        try:
            result = plant.step(state, speeds, dt)
        except (ValueError, FloatingPointError) as exc:
            return state, load, icr, f"plant failed: {exc}"
        load = _resistive_load(state, result.state, result.load_torque_nm, share, half, dt)
        state, icr = result.state, result.icr
        sensors.accumulate(speeds, dt)
        if not state.is_finite():
            return state, load, icr, "non-finite plant state"
    return state, load, icr, None
