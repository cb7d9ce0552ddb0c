"""The simulated vehicle: plant, actuators and sensors advanced one control period at a time.

:class:`SimulatedVehicle` is everything of the closed loop except the controller, so the same
object serves the in-process loop (:func:`trackmpc.sim.simulate.closed_loop`) and the ROS 2
simulator node, which speaks topics instead of calling a controller.

Timing (per control period Ts = 0.1 s, Table 1):

1. at t_k the sensors sample the true state (GNSS/IMU at 10 Hz; encoders count the pulses of
   the last period) -- :meth:`SimulatedVehicle.measure`;
2. the command goes to the actuators (motor velocity loops with lag, delay and torque/power
   limits), which are coupled to the plant every ``COUPLING_S`` (20 ms): the actuators get the
   plant's load torque and give the actual track speeds; the plant integrates internally at its
   own rate (kinematic: RK4 at 100 Hz; dynamic: 500 Hz) -- :meth:`SimulatedVehicle.advance`.

GNSS latency.  When the receiver's fix is older than the sample instant (latency, epoch offset:
:mod:`trackmpc.sim.sensors`), the vehicle keeps the true states of the last
``HISTORY_S`` seconds at every coupling instant and gives the sensors the state at the fix's
epoch, linearly interpolated between the two coupling instants around it (20 ms apart: at
0.6 m/s and 0.5 rad/s the chord of the arc is 0.15 mm off the arc); before the start, the
initial state.

Randomness (sensor noise) comes from a NumPy generator seeded by ``SeedSequence(setup.seed)``.
"""

from __future__ import annotations

from collections import deque

import numpy as np

from trackmpc.interfaces import Measurement
from trackmpc.model.kinematics import ICR, track_speeds_for
from trackmpc.sim.actuators import TrackActuators
from trackmpc.sim.base import Plant, PlantState
from trackmpc.sim.sensors import SensorSuite
from trackmpc.sim.setup import SimulationSetup

__all__ = ["COUPLING_S", "HISTORY_S", "SimulatedVehicle", "interpolate_state"]

#: Actuator <-> plant coupling period (s): 50 Hz, 7x faster than the 0.15 s motor lag; the
#: plants integrate internally at their own, finer rate.
COUPLING_S = 0.02
#: Length of the state history kept for a delayed GNSS fix, beyond latency + one period (s).
HISTORY_S = 0.1
#: PlantState fields interpolated for a delayed fix (the pose and the attitude it is taken at).
_POSE_FIELDS = ("x_m", "y_m", "z_m", "theta_rad", "pitch_rad", "roll_rad")


class SimulatedVehicle:
    """Plant + actuators + sensors of one setup (module docstring).

    Attributes
    ----------
    state : PlantState
        The true state now.
    icr : ndarray, shape (3,)
        The ICR geometry the plant realised in the last sub-step (NaN before the first).
    """

    def __init__(self, setup: SimulationSetup) -> None:
        self.setup = setup
        rng = np.random.default_rng(np.random.SeedSequence(setup.seed))
        self.sensors = SensorSuite(setup.vehicle, setup.sensors, rng)
        self.actuators = TrackActuators(setup.vehicle, setup.actuators)
        self.actuators.reset()
        self.plant: Plant = setup.plant
        self.state: PlantState = self.plant.initial_state(np.array(setup.start_pose))
        self.icr = np.full(3, np.nan)
        self._load = np.zeros(2)
        self._share = _inertia_share(self.plant, self.actuators)
        self._ideal = ICR.ideal(setup.vehicle.track_gauge_m)
        self._n_couple = max(1, int(round(setup.period_s / COUPLING_S)))
        self._t = 0.0
        self._history: deque[tuple[float, PlantState]] | None = None
        if setup.sensors.delayed:
            keep = setup.sensors.latency_s + setup.sensors.period_s + HISTORY_S
            self._history = deque(
                [(0.0, self.state)], maxlen=int(keep / COUPLING_S) + self._n_couple + 2
            )

    @property
    def track_speeds_mps(self) -> np.ndarray:
        """Actual track speeds now (m/s), shape (2,)."""
        return self.actuators.speeds_mps

    def measure(self, t_s: float, period_s: float) -> Measurement:
        """What the sensors report at true time ``t_s`` (``period_s`` since the last sample)."""
        fix = None
        if self._history is not None:
            fix = self.state_at(self.sensors.gnss_epoch_s(t_s))
        return self.sensors.measure(
            t_s, self.state, self.actuators.sprocket_speeds_mps, period_s, fix
        )

    def state_at(self, t_s: float) -> PlantState:
        """The true state at an earlier time ``t_s`` (module docstring: GNSS latency); the
        current state when no history is kept or ``t_s`` is not in the past."""
        history = self._history
        if history is None or t_s >= history[-1][0]:
            return self.state
        if t_s <= history[0][0]:
            return history[0][1]
        for (t0, s0), (t1, s1) in zip(reversed(list(history)[:-1]), reversed(history)):
            if t0 <= t_s:
                return interpolate_state(s0, s1, (t_s - t0) / (t1 - t0))
        return history[0][1]

    def advance(self, command_mps: np.ndarray, period_s: float) -> str | None:
        """Drive the actuators with ``command_mps`` for one period; a failure reason or None."""
        u = np.asarray(command_mps, dtype=float)
        dt = period_s / self._n_couple
        for _ in range(self._n_couple):
            speeds = self.actuators.step(u, self._load, dt)
            try:
                result = self.plant.step(self.state, speeds, dt)
            except (ValueError, FloatingPointError) as exc:
                return f"plant failed: {exc}"
            self._load = _resistive_load(
                self.state, result.state, result.load_torque_nm, self._share, self._ideal, dt
            )
            self.state, self.icr = result.state, result.icr
            self.sensors.accumulate(self.actuators.sprocket_speeds_mps, dt)
            self._t += dt
            if self._history is not None:
                self._history.append((self._t, self.state))
            if not self.state.is_finite():
                return "non-finite plant state"
        return None


def interpolate_state(before: PlantState, after: PlantState, fraction: float) -> PlantState:
    """The pose and attitude linearly interpolated ``fraction`` (0..1) of the way from
    ``before`` to ``after`` (heading unwrapped, as the plants keep it); the other fields are
    ``after``'s."""
    changes = {
        name: getattr(before, name) + fraction * (getattr(after, name) - getattr(before, name))
        for name in _POSE_FIELDS
    }
    return after.replace(t_s=before.t_s + fraction * (after.t_s - before.t_s), **changes)


def _track_ground_speeds(state: PlantState, ideal: ICR) -> np.ndarray:
    """Ground speed of the body at the left/right track centre lines (m/s): the ideal-ICR
    inversion of the body velocity (:func:`trackmpc.model.kinematics.track_speeds_for`)."""
    return np.array(track_speeds_for(state.v_x_mps, state.omega_radps, ideal))


def _inertia_share(plant: Plant, actuators: TrackActuators) -> float:
    """(m/2) r (kg m) for a plant that integrates the vehicle's inertia itself, else 0.

    The actuator model carries half the vehicle mass in its inertia (the track is tied to the
    vehicle through the soil).  A plant that integrates the vehicle's inertia (the dynamic plant)
    returns a sprocket torque that includes that same inertial force; passing it on would count
    the vehicle mass twice and, on stiff soils (heavy clay: K = 6 mm, c = 69 kPa), makes the
    explicit 50 Hz coupling drive a saturated track backwards.  :func:`_resistive_load` removes
    ``(m/2) a_track r``, leaving rolling, grade and turning resistance.
    """
    if not plant.models_inertia:
        return 0.0
    vehicle = actuators.vehicle
    return 0.5 * vehicle.mass_properties().mass_kg * vehicle.sprocket_radius_m


def _resistive_load(
    before: PlantState, after: PlantState, load: np.ndarray, share: float, ideal: ICR, dt: float
) -> np.ndarray:
    """The load torque the actuators must see: the plant's sprocket torque less the inertia
    share (see :func:`_inertia_share`)."""
    if share == 0.0:
        return load
    accel = (_track_ground_speeds(after, ideal) - _track_ground_speeds(before, ideal)) / dt
    return load - share * accel
