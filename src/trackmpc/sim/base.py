"""Shared types of the simulated plants: the true vehicle state and one plant step's outputs.

Every plant (``plant_kinematic``, ``plant_dynamic``) is a pure function of its state: ``step``
takes a :class:`PlantState` and the actual track speeds delivered by the actuators, and returns a
new state plus the load torque the tracks put on the sprockets (which the actuators need for their
torque and power limits).  The simulator owns the loop.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Protocol

import numpy as np

from trackmpc._validate import FINITE, Validated, param

__all__ = ["Plant", "PlantState", "PlantStep", "WorldRectangle"]


@dataclass(frozen=True, kw_only=True)
class WorldRectangle(Validated):
    """An axis-aligned rectangle of the world plane (m), ``x_min < x_max``, ``y_min < y_max``:
    the soil patches of the kinematic plant, the canopy zones of the GNSS model.

    Parameters
    ----------
    x_min_m, x_max_m, y_min_m, y_max_m : float
        World-frame extent (m).
    """

    x_min_m: float = param(constraint=FINITE)
    x_max_m: float = param(constraint=FINITE)
    y_min_m: float = param(constraint=FINITE)
    y_max_m: float = param(constraint=FINITE)

    def __post_init__(self) -> None:
        super().__post_init__()
        if not self.x_max_m > self.x_min_m:
            self._reject("x_max_m", f"> x_min_m = {self.x_min_m}")
        if not self.y_max_m > self.y_min_m:
            self._reject("y_max_m", f"> y_min_m = {self.y_min_m}")

    def contains(self, x_m: float, y_m: float) -> bool:
        """True when the world point (x, y) lies inside the rectangle (edges included)."""
        return self.x_min_m <= x_m <= self.x_max_m and self.y_min_m <= y_m <= self.y_max_m


@dataclass(frozen=True, kw_only=True)
class PlantState:
    """True state of the vehicle (world frame X east, Y north, Z up; body frame x fwd, y left).

    Attributes
    ----------
    t_s : float
        Simulation time (s).
    x_m, y_m, z_m : float
        Position of the vehicle's geometric centre on the ground (m).
    theta_rad : float
        Heading (rad), not wrapped (continuous).
    pitch_rad, roll_rad : float
        Attitude imposed by the terrain (rad), Z-Y-X Euler angles.
    v_x_mps, v_y_mps : float
        Body-frame longitudinal and lateral velocity (m/s).
    omega_radps : float
        Yaw rate (rad/s).
    """

    t_s: float = 0.0
    x_m: float = 0.0
    y_m: float = 0.0
    z_m: float = 0.0
    theta_rad: float = 0.0
    pitch_rad: float = 0.0
    roll_rad: float = 0.0
    v_x_mps: float = 0.0
    v_y_mps: float = 0.0
    omega_radps: float = 0.0

    @property
    def pose(self) -> np.ndarray:
        """``[x, y, theta]``, shape (3,)."""
        return np.array([self.x_m, self.y_m, self.theta_rad])

    def is_finite(self) -> bool:
        """True when every field is a finite number."""
        return bool(
            np.all(
                np.isfinite(
                    [
                        self.t_s,
                        self.x_m,
                        self.y_m,
                        self.z_m,
                        self.theta_rad,
                        self.pitch_rad,
                        self.roll_rad,
                        self.v_x_mps,
                        self.v_y_mps,
                        self.omega_radps,
                    ]
                )
            )
        )

    def replace(self, **changes: float) -> PlantState:
        """A copy with some fields changed."""
        return replace(self, **changes)


@dataclass(frozen=True, kw_only=True)
class PlantStep:
    """Result of one plant integration step.

    Attributes
    ----------
    state : PlantState
        State at the end of the step.
    load_torque_nm : ndarray, shape (2,)
        Torque the ground reaction puts on the left/right sprocket (N m), positive when the motor
        must drive forward against it; the actuators' torque and power limits act on it.
    icr : ndarray, shape (3,)
        The effective ICR geometry ``[y_l, y_r, x_c]`` the plant realised in this step (m);
        NaN where undefined (for example at standstill).  Ground truth for estimator studies.
    """

    state: PlantState
    load_torque_nm: np.ndarray
    icr: np.ndarray


class Plant(Protocol):
    """What the closed-loop simulator needs from a plant.

    The simulator calls :meth:`step` every actuator coupling period (20 ms); the plant sub-steps
    internally at whatever rate its model needs.
    """

    #: Label of the model in run metadata (``"kinematic"``, ``"dynamic"``, ...).
    kind: str
    #: True when the plant integrates the vehicle's inertia itself, so the actuators must not
    #: carry it twice (:func:`trackmpc.sim.world._inertia_share`).
    models_inertia: bool

    def initial_state(self, pose: np.ndarray, t_s: float = 0.0) -> PlantState:
        """A resting state at ``pose = [x, y, theta]`` on the terrain."""
        ...

    def step(self, state: PlantState, track_speeds_mps: np.ndarray, dt_s: float) -> PlantStep:
        """Advance by ``dt_s`` with the given actual track wrapping speeds ``[v_sl, v_sr]``."""
        ...
