"""Dynamic truth plant: Eq. 1 body dynamics driven by distributed track-soil shear forces.

The field-like plant (paper Sec. 3.2): the track speeds are inputs; the body velocity, and with
it the ICR geometry of the tracks, emerge from the shear forces the soil develops under each
track.  Body frame x forward, y left, on the local terrain plane; CoG velocity ``(u, w)`` (m/s)
and yaw rate ``omega`` (rad/s) about the combined CoG G = (c1, c2, h) (Eq. 1)::

    delta m (du/dt) - m omega w = sum F_x + m g sin(beta)
          m (dw/dt) + m omega u = sum F_y - m g cos(beta) sin(gamma)
                  J (domega/dt) = sum M_z

with pitch beta (positive nose down), roll gamma (positive left side up), ``delta`` the rotational
mass coefficient (default 1.05) and m, J, G from :meth:`VehicleParams.mass_properties` (payload
included).  :class:`PlantState` refers to the geometric centre o, whose pose is integrated in the
world frame (X east, Y north, Z up) with the rotation of Eq. 4.

Track-soil contact (Wong, *Theory of Ground Vehicles*, 4th ed., Ch. 7).  Each patch (y_s = +-B/2)
has N elements of area ``A = b L / N`` at ``x_i``; an element has travelled
``l_i = L/2 - sign(v_s) x_i`` since it entered the contact, in the time ``l_i / v_e`` with
``v_e = max(|v_s|, v_min)``; with ``q_i = sign(v_s) (L^2/4 - x_i^2) / 2``::

    v_jx = v_ox - omega y_s - v_s,    v_jy = v_oy + omega x_i       slip velocity (m/s)
    j_x = v_jx l_i / v_e,    j_y = (v_oy l_i + omega q_i) / v_e     shear displacement (m)
    tau = (c + p tan(phi)) (1 - exp(-j / K))                        shear stress (Pa)

(``integrated``, the default; ``local`` takes ``j = |v_j| l_i / v_e``), the force ``A tau``
opposing the slip, plus a rolling resistance ``f_r N_s`` per track.  The normal pressure is
linear along each track (triangular beyond the kern), its track loads and centre of pressure from
the moment balance of ``F_e = m (g_body - a_G)`` at the CoG height h.  Integration: sub-steps
``h <= substep_s`` (2 ms), linearly implicit in the body velocity with the secant conductances
``g_i = A tau_i / |v_j,i|`` frozen (3x3 solve), then the pose (semi-implicit Euler).  Outputs:
sprocket load torques (N m) and the realised ICR geometry ``y_l = (v_x - v_sl)/omega``,
``y_r = (v_x - v_sr)/omega``, ``x_c = -v_y/omega`` (m).  Full model: docs/models.md.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import Enum
from typing import TYPE_CHECKING

import numpy as np

from trackmpc._validate import (
    POSITIVE,
    Choice,
    InstanceOf,
    Integer,
    Maybe,
    Real,
    Validated,
    check,
    param,
)
from trackmpc.errors import InvalidParameterError
from trackmpc.model.vehicle import GRAVITY_MPS2, MassProperties, VehicleParams
from trackmpc.sim.base import PlantState, PlantStep
from trackmpc.sim.soil import SoilField, SoilParams, SoilVariation, soil_preset
from trackmpc.sim.track_contact import make_kernels
from trackmpc.sim.track_contact_compiled import make_compiled_advance
from trackmpc.terrain import FlatTerrain

if TYPE_CHECKING:
    from trackmpc.terrain import Terrain

__all__ = [
    "ContactForces",
    "DynamicPlant",
    "DynamicPlantConfig",
    "PlantKernel",
    "ShearDisplacement",
]


class ShearDisplacement(str, Enum):
    """How the shear displacement of a track element is computed (module docstring)."""

    INTEGRATED = "integrated"  # time integral of the slip velocity along the path (Wong Ch. 7)
    LOCAL = "local"  # |v_j| * contact time


class PlantKernel(str, Enum):
    """Which implementation of the sub-step loop runs (the same equations)."""

    NUMPY = "numpy"  # trackmpc.sim.track_contact: the reference (golden logs, test set)
    COMPILED = "compiled"  # trackmpc.sim.track_contact_compiled: one C call per terrain read


@dataclass(frozen=True, kw_only=True)
class DynamicPlantConfig(Validated):
    """Numerical and modelling options of :class:`DynamicPlant`.

    Parameters
    ----------
    substep_s : float
        Largest integration sub-step (s), in (0, 0.002]: >= 500 Hz.
    elements_per_track : int
        Contact elements along each track, in [4, 200] (default 24).
    rolling_resistance_coefficient : float or None
        Overrides the soil's motion resistance coefficient f_r when given, in [0, 1).
    slip_velocity_regularisation_mps : float
        eps of the slip direction ``v_j / sqrt(|v_j|^2 + eps^2)`` (m/s), > 0.
    min_contact_speed_mps : float
        v_min bounding the contact time ``l / max(|v_s|, v_min)`` (m/s), > 0.
    rolling_resistance_regularisation_mps : float
        Speed over which the rolling resistance changes sign smoothly (m/s), > 0.
    rotational_mass_coefficient : float
        Eq. 1's delta, in [1, 2] (default 1.05).
    shear_displacement : ShearDisplacement or str
        ``integrated`` (default) or ``local`` (module docstring).
    attitude_update_s : float
        Period at which the terrain attitude is re-read inside a step (s), > 0 (default 0.02:
        12 mm of travel at 0.6 m/s, far below the 0.95 m footprint the attitude averages over;
        each read is a ``Terrain.resting_pose`` call, ~50-100 us).  The attitude at the end of
        every step is always read.
    icr_min_yaw_rate_radps : float
        Below this |omega| the reported ICR geometry is NaN (rad/s), > 0.
    gravity_mps2 : float
        Gravitational acceleration (m/s^2), > 0.
    kernel : PlantKernel or str
        ``numpy`` (default: the reference implementation, with which the golden logs and every
        recorded result but the ``paper-question`` campaign were made) or ``compiled`` (the same
        equations as one JIT-compiled CasADi call per terrain read,
        :mod:`trackmpc.sim.track_contact_compiled`: a 1.5-2.7x faster world; agrees with
        ``numpy`` to rounding, so a seeded run is reproducible with either kernel but the two
        differ in the last digits).
    """

    substep_s: float = param(0.002, Real(0.0, 0.002, low_open=True))  # >= 500 Hz
    elements_per_track: int = param(24, Integer(4, 200))
    rolling_resistance_coefficient: float | None = param(
        None, Maybe(Real(0.0, 1.0, high_open=True), "the soil's coefficient")
    )
    slip_velocity_regularisation_mps: float = param(1e-5, POSITIVE)
    min_contact_speed_mps: float = param(0.005, POSITIVE)
    rolling_resistance_regularisation_mps: float = param(0.01, POSITIVE)
    rotational_mass_coefficient: float = param(1.05, Real(1.0, 2.0))  # Eq. 1: delta
    shear_displacement: ShearDisplacement = param(
        ShearDisplacement.INTEGRATED, Choice(ShearDisplacement)
    )
    attitude_update_s: float = param(0.02, POSITIVE)
    icr_min_yaw_rate_radps: float = param(1e-3, POSITIVE)
    gravity_mps2: float = param(GRAVITY_MPS2, POSITIVE)
    kernel: PlantKernel = param(PlantKernel.NUMPY, Choice(PlantKernel))


@dataclass(frozen=True, kw_only=True)
class ContactForces:
    """Track-soil forces at one state (body frame; index 0 = left track, 1 = right track).

    Attributes
    ----------
    normal_load_n : ndarray (2,)
        Normal load of each track (N).
    thrust_n : ndarray (2,)
        Longitudinal shear force of each track (N), forward positive.
    lateral_force_n : ndarray (2,)
        Lateral shear force of each track (N), left positive.
    rolling_resistance_n : ndarray (2,)
        Signed longitudinal motion resistance of each track (N).
    force_n : ndarray (2,)
        Sum of all ground forces ``(F_x, F_y)`` on the vehicle (N).
    yaw_moment_nm : float
        Moment of all ground forces about the CoG (N m).
    gravity_n : ndarray (2,)
        In-plane slope gravity ``m (g_x, g_y)`` (N).
    sprocket_torque_nm : ndarray (2,)
        ``r * thrust``: load torque on each sprocket (N m).
    pressure_pa : ndarray (2, N)
        Normal pressure of every element (Pa).
    shear_displacement_m : ndarray (2, N)
        Shear displacement of every element (m).
    element_x_m : ndarray (N,)
        Element centres along the track, from the front (m).
    """

    normal_load_n: np.ndarray
    thrust_n: np.ndarray
    lateral_force_n: np.ndarray
    rolling_resistance_n: np.ndarray
    force_n: np.ndarray
    yaw_moment_nm: float
    gravity_n: np.ndarray
    sprocket_torque_nm: np.ndarray
    pressure_pa: np.ndarray
    shear_displacement_m: np.ndarray
    element_x_m: np.ndarray


class DynamicPlant:
    """Eq. 1 body dynamics with distributed track-soil shear forces (module docstring).

    Parameters
    ----------
    vehicle : VehicleParams
        Geometry, mass and payload (paper Table 1).
    terrain : Terrain
        Ground truth; ``resting_pose(x, y, theta, vehicle) -> (z, pitch, roll)`` (the footprint
        plane behind ``Terrain.attitude``).
    soil : SoilParams or str
        Soil shear parameters or a preset name (:func:`trackmpc.sim.soil.soil_preset`).
    config : DynamicPlantConfig
        Numerical and modelling options.
    variation : SoilVariation or None
        Spatial heterogeneity of the soil (:mod:`trackmpc.sim.soil`); None or ``sigma = 0``:
        homogeneous.
    """

    def __init__(
        self,
        vehicle: VehicleParams,
        terrain: Terrain,
        soil: SoilParams | str = "compacted_orchard",
        config: DynamicPlantConfig = DynamicPlantConfig(),
        variation: SoilVariation | None = None,
    ) -> None:
        if isinstance(soil, str):
            soil = soil_preset(soil)
        check("DynamicPlant", "soil", soil, InstanceOf(SoilParams))
        check("DynamicPlant", "config", config, InstanceOf(DynamicPlantConfig))
        check("DynamicPlant", "vehicle", vehicle, InstanceOf(VehicleParams))
        check("DynamicPlant", "variation", variation, Maybe(InstanceOf(SoilVariation), "none"))
        self.vehicle = vehicle
        self.terrain = terrain
        self.soil = soil
        self.config = config
        self.variation = variation
        #: The soil scale field, or None on homogeneous soil.
        self.soil_field: SoilField | None = (
            variation.field() if variation is not None and variation.active else None
        )
        self.substep_s = float(config.substep_s)
        self._mass_properties = vehicle.mass_properties()
        cog = self._mass_properties.cog_m
        self._cog_xy = (float(cog[0]), float(cog[1]))
        self._flat = isinstance(terrain, FlatTerrain)
        n = int(config.elements_per_track)
        length = float(vehicle.contact_length_m)
        self._x = length * (0.5 - (np.arange(n) + 0.5) / n)  # element centres, front first
        self._contact, self._path, self._advance, self._soil_at = make_kernels(self)
        if config.kernel is PlantKernel.COMPILED:
            self._advance = make_compiled_advance(self, self._soil_at)

    # ------------------------------------------------------------------ public interface

    @property
    def mass_properties(self) -> MassProperties:
        """Mass, yaw inertia about the CoG and CoG position used by the plant."""
        return self._mass_properties

    @property
    def element_x_m(self) -> np.ndarray:
        """Contact element centres along each track, front first (m), shape (N,)."""
        return self._x.copy()

    #: Label in run metadata.
    kind = "dynamic"
    #: The body equations integrate the vehicle's inertia (the simulator then removes the
    #: inertial share from the load torque it passes to the actuators, see sim/world.py).
    models_inertia = True

    def initial_state(self, pose: np.ndarray, t_s: float = 0.0) -> PlantState:
        """A resting state at ``pose = [x, y, theta]`` on the terrain."""
        x, y, theta = (float(v) for v in np.asarray(pose, dtype=float).reshape(3))
        z, pitch, roll = self.resting_pose(x, y, theta)
        return PlantState(
            t_s=float(t_s), x_m=x, y_m=y, z_m=z, theta_rad=theta, pitch_rad=pitch, roll_rad=roll
        )

    def step(self, state: PlantState, track_speeds_mps: np.ndarray, dt_s: float) -> PlantStep:
        """Advance by ``dt_s`` with the actual track wrapping speeds ``[v_sl, v_sr]`` (m/s).

        ``dt_s`` is split into equal sub-steps no longer than ``substep_s``; the track speeds are
        held.  ``state`` must come from :meth:`initial_state` or a previous step (its attitude is
        the terrain's at its pose).  The load torque is the mean over the step.
        """
        dt_s = float(dt_s)
        if not (math.isfinite(dt_s) and dt_s > 0):
            raise InvalidParameterError(
                f"DynamicPlant.step dt_s = {dt_s!r} is not allowed: it must be a finite number > 0"
            )
        vs_l, vs_r = float(track_speeds_mps[0]), float(track_speeds_mps[1])
        if not (math.isfinite(vs_l) and math.isfinite(vs_r)):
            raise InvalidParameterError(
                f"DynamicPlant.step track_speeds_mps = {track_speeds_mps!r} is not allowed: both "
                "must be finite"
            )
        n_sub = max(1, math.ceil(dt_s / self.substep_s - 1e-9))
        h = dt_s / n_sub
        n_att = max(1, round(self.config.attitude_update_s / h))
        c1, c2 = self._cog_xy
        om = float(state.omega_radps)
        (x, y, z, th, beta, gam, u, w, om, torque_l, torque_r) = self._advance(
            float(state.x_m),
            float(state.y_m),
            float(state.z_m),
            float(state.theta_rad),
            float(state.pitch_rad),
            float(state.roll_rad),
            float(state.v_x_mps) - om * c2,
            float(state.v_y_mps) + om * c1,
            om,
            vs_l,
            vs_r,
            h,
            n_sub,
            n_att,
        )
        v_x = u + om * c2
        v_y = w - om * c1
        new_state = PlantState(
            t_s=state.t_s + dt_s,
            x_m=x,
            y_m=y,
            z_m=z,
            theta_rad=th,
            pitch_rad=beta,
            roll_rad=gam,
            v_x_mps=v_x,
            v_y_mps=v_y,
            omega_radps=om,
        )
        scale = float(self.vehicle.sprocket_radius_m) / n_sub
        torque = np.array([torque_l * scale, torque_r * scale])
        if abs(om) >= self.config.icr_min_yaw_rate_radps:
            icr = np.array([(v_x - vs_l) / om, (v_x - vs_r) / om, -v_y / om])
        else:
            icr = np.full(3, np.nan)
        return PlantStep(state=new_state, load_torque_nm=torque, icr=icr)

    def contact_forces(self, state: PlantState, track_speeds_mps: np.ndarray) -> ContactForces:
        """Track-soil forces at ``state`` with track speeds ``[v_sl, v_sr]`` (diagnostics).

        The contact model of the integrator, evaluated explicitly at the state's velocity and
        attitude (loads with the same fixed-point pass).
        """
        vs_l, vs_r = float(track_speeds_mps[0]), float(track_speeds_mps[1])
        mp = self._mass_properties
        m = float(mp.mass_kg)
        c1, c2, _ = (float(v) for v in mp.cog_m)
        g = float(self.config.gravity_mps2)
        om = state.omega_radps
        u = state.v_x_mps - om * c2
        w = state.v_y_mps + om * c1
        cb = math.cos(state.pitch_rad)
        gx = g * math.sin(state.pitch_rad)
        gy = -g * cb * math.sin(state.roll_rad)
        weight = m * g * cb * math.cos(state.roll_rad)
        elements = self._soil_at(state.x_m, state.y_m, state.theta_rad)
        (s_l, s_r, sx_tot, sx2_tot, g_rl, g_rr, n_l, n_r, sx_l, sx_r, vg_l, vg_r, k, shape, j) = (
            self._contact(
                u,
                w,
                om,
                gx,
                gy,
                weight,
                vs_l,
                vs_r,
                (self._path(vs_l), self._path(vs_r)),
                True,
                elements,
            )
        )
        area = float(self.vehicle.track_width_m) * float(self.vehicle.contact_length_m)
        pressure = np.array([[n_l], [n_r]]) / area * shape
        if elements is None:
            tau = self.soil.cohesion_pa + self.soil.friction_coefficient * pressure
        else:
            tau = elements[0] + elements[1] * pressure
        cond = (-area / self._x.size) * k * tau  # g_i = A tau_i / |v_j|_eps >= 0
        sy = (w - om * c1) + om * self._x
        thrust = np.array([-s_l * sx_l, -s_r * sx_r])
        lateral = -(cond @ sy)
        rolling = np.array([-g_rl * vg_l, -g_rr * vg_r])
        y_l, y_r = 0.5 * self.vehicle.track_gauge_m - c2, -0.5 * self.vehicle.track_gauge_m - c2
        mz = (
            y_l * (s_l * sx_l + g_rl * vg_l)
            + y_r * (s_r * sx_r + g_rr * vg_r)
            - w * sx_tot
            - om * sx2_tot
        )
        return ContactForces(
            normal_load_n=np.array([n_l, n_r]),
            thrust_n=thrust,
            lateral_force_n=lateral,
            rolling_resistance_n=rolling,
            force_n=np.array([float(np.sum(thrust) + np.sum(rolling)), float(np.sum(lateral))]),
            yaw_moment_nm=float(mz),
            gravity_n=m * np.array([gx, gy]),
            sprocket_torque_nm=float(self.vehicle.sprocket_radius_m) * thrust,
            pressure_pa=pressure,
            shear_displacement_m=j,
            element_x_m=self._x.copy(),
        )

    def resting_pose(self, x: float, y: float, theta: float) -> tuple[float, float, float]:
        """``(z, pitch, roll)`` of the vehicle resting on the terrain at ``(x, y, theta)``."""
        if self._flat:  # z = 0 and level: exact, and skips the generic footprint fit
            return 0.0, 0.0, 0.0
        z, pitch, roll = self.terrain.resting_pose(x, y, theta, self.vehicle)
        return float(z), float(pitch), float(roll)
