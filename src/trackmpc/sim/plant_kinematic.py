"""Kinematic truth plant: the paper's Eq. 4 kinematics driven by a hidden ground-truth slip law.

The plant of the paper's simulation study (Sec. 3.1).  Each sub-step (``substep_s <= 0.01 s``)
integrates Eq. 4 (``trackmpc.model.kinematics``, RK4) with the ICR geometry and longitudinal slip
ratio ``i`` of :class:`HiddenSlipLaw` at the current pose, attitude and track speeds, with the
inputs ``u_eff = (1 - i) [v_sl, v_sr]``, then rests the vehicle on the terrain's footprint plane
(``Terrain.resting_pose``).  Frames (REP 103): world X east, Y north, Z up; body x forward, y
left; pitch positive nose down, roll positive left side up; lengths in m, speeds in m/s.

Hidden slip law, deliberately outside Eq. 5 (even in rho, saturating, dependent on speed, load,
slope and position), with ``s = v_sl + v_sr``, ``v = s/2`` and eps = 0.05 m/s::

    |rho| = |v_sl - v_sr| / sqrt(s^2 + eps^2),    a_lat = v (v_sr - v_sl) / B
    S     = soil(x, y) (m / m_ref)^q (1 + k_slope sin(tilt)),   cos(tilt) = cos(pitch) cos(roll)
    D     = min(S [a0 + a1 tanh(|rho|/rho0)^p + a2 tanh(|a_lat|/a_ref)], D_max)
    w     = (|v_sr| - |v_sl|) / (|v_sl| + |v_sr| + eps)          (+1: left track inner)
    y_l   =  B/2 + D (1 - alpha w),    y_r = -B/2 - D (1 + alpha w)
    x_c   = clip(c1 + soil tanh(v / v0) L |a_lat| / (2 mu g), -0.4 L, 0.4 L)    (Eq. 2 shift)
    i     = clip(soil (m/m_ref)^q [i0 + g_i max(0, -sin(pitch) tanh(v / v0))], 0, i_max)

where ``soil`` is the product of the scales of the :class:`SoilPatch` es containing (x, y).
Load torque (N m), a steady-state estimate per track (the actuators add the inertia)::

    N = m g cos(pitch) cos(roll),   F_roll = f (N/2) tanh(v_s / v0),   F_grd = -m g sin(pitch) / 2
    mu_t = min(mu_max, mu_max |omega| B / (0.925 |omega| B + 0.15 |v_x| + eps))      (Nikitin)
    M_r = mu_t N L / 4 sign(omega),    T_l = r (F_roll,l + F_grd - M_r / B)
    T_r = r (F_roll,r + F_grd + M_r / B)
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from trackmpc._validate import (
    NON_NEGATIVE,
    POSITIVE,
    InstanceOf,
    Real,
    Validated,
    Vector,
    check,
    param,
)
from trackmpc.model.kinematics import ICR, Integrator, body_velocity, discrete_step
from trackmpc.model.vehicle import GRAVITY_MPS2, MassProperties, VehicleParams
from trackmpc.sim.base import PlantState, PlantStep, WorldRectangle

if TYPE_CHECKING:  # the terrain module is only needed for its interface here
    from trackmpc.terrain import Terrain

__all__ = ["HiddenSlipLaw", "KinematicSlipPlant", "SlipCondition", "SoilPatch", "TrackResistance"]

#: Regularisation speed of |rho| and of the track-inner/outer weight (m/s).
_RHO_EPS_MPS = 0.05
#: Speed over which direction-dependent terms change sign smoothly (m/s).
_SIGN_SPEED_MPS = 0.05
#: Regularisation of Nikitin's turning resistance through omega = 0 (m/s).
_TURN_EPS_MPS = 0.01
#: Below this total track speed the vehicle is at rest and the ICR is undefined (m/s).
_REST_SPEED_MPS = 1e-9
#: [0, 1): ratios and asymmetries.
_UNIT_HALF_OPEN = Real(0.0, 1.0, high_open=True)
#: RK4 step of the plant: >= 100 Hz (s).
_SUBSTEP = Real(0.0, 0.01, low_open=True)


@dataclass(frozen=True, kw_only=True)
class SoilPatch(WorldRectangle):
    """A rectangular patch of soil (world frame) that scales the hidden slip law.

    Parameters
    ----------
    x_min_m, x_max_m, y_min_m, y_max_m : float
        World-frame extent (m); ``x_min < x_max``, ``y_min < y_max``.
    scale : float
        Multiplier of all slip effects inside the patch (> 0; 2 = a soft, wet patch).
    """

    scale: float = param(constraint=POSITIVE)


@dataclass(frozen=True)
class SlipCondition:
    """What the hidden slip law gives at one operating point.

    Attributes
    ----------
    icr : ICR
        Track ICR geometry (m), always physical: ``y_l >= B/2 > 0 > -B/2 >= y_r``,
        ``|x_c| <= 0.4 L``.
    slip_ratio : float
        Longitudinal slip ratio i in [0, i_max]; the ground sees ``(1 - i)`` times the track speeds.
    """

    icr: ICR
    slip_ratio: float


def _example_patch() -> SoilPatch:
    return SoilPatch(x_min_m=0.0, x_max_m=1.0, y_min_m=0.0, y_max_m=1.0, scale=1.0)


@dataclass(frozen=True, kw_only=True)
class HiddenSlipLaw(Validated):
    """Ground-truth track slip of the simulated vehicle (equations in the module docstring).

    The values are assumptions chosen to give realistic magnitudes on orchard soil (ICR spread
    5-40 % wider than B in ordinary turns, up to ~2 B in a loaded pivot turn on a slope; slip
    ratio 3 % empty on the flat to ~8 % with 100 kg uphill); the paper identifies slip online and
    publishes no ground-truth law.  Use :meth:`none` for an ideal, slip-free plant.

    Parameters
    ----------
    base_shift_m : float
        a0, outward ICR shift present at any turning ratio (m), >= 0.
    turning_shift_m : float
        a1, saturating outward shift with the turning ratio (m), >= 0.
    turning_ratio_scale : float
        rho0, |rho| at which the turning term is at tanh(1) of its saturation, > 0.
    turning_exponent : float
        p, exponent of the tanh term (> 1 makes the law flat at rho = 0), > 0.
    lateral_accel_shift_m : float
        a2, saturating outward shift with the lateral acceleration (m), >= 0.
    lateral_accel_scale_mps2 : float
        a_ref (m/s^2), > 0.
    outer_track_asymmetry : float
        alpha in [0, 1): the outer track's ICR shifts (1 + alpha) times the mean, the inner's
        (1 - alpha) times.
    max_shift_m : float
        D_max, cap of the outward shift per track (m), > 0; default B/2 of Table 1, so the
        effective gauge stays below about 2 B.
    reference_mass_kg : float
        m_ref, mass at which the load factor is 1 (kg); default the bare vehicle, Table 1.
    mass_exponent : float
        q of the load factor (m/m_ref)^q, >= 0.
    slope_gain : float
        k_slope, growth of slip with the sine of the terrain tilt under the vehicle, >= 0.
    cog_pole_gain : float
        Multiplier of the payload's CoG offset c1 in x_c (Eq. 2: s0 = c1 + ...), >= 0.
    pole_shift_friction : float
        mu of the centrifugal pole shift L F_Gy / (2 mu m g) (Eq. 2), > 0; ``math.inf`` disables it.
    max_pole_fraction : float
        x_max / L, in (0, 0.5).
    slip_ratio_base : float
        i0, slip ratio empty on the flat, in [0, 1).
    slip_ratio_grade_gain : float
        g_i, slip ratio per unit sine of the uphill grade, >= 0.
    max_slip_ratio : float
        i_max, in [0, 1).
    patches : tuple of SoilPatch
        Soil patches scaling the law where the vehicle is; empty = uniform soil.
    """

    base_shift_m: float = param(0.02, NON_NEGATIVE)
    turning_shift_m: float = param(0.10, NON_NEGATIVE)
    turning_ratio_scale: float = param(0.3, POSITIVE)
    turning_exponent: float = param(1.5, POSITIVE)
    lateral_accel_shift_m: float = param(0.04, NON_NEGATIVE)
    lateral_accel_scale_mps2: float = param(0.3, POSITIVE)
    outer_track_asymmetry: float = param(0.3, _UNIT_HALF_OPEN)
    max_shift_m: float = param(0.34, POSITIVE)  # B/2, Table 1
    reference_mass_kg: float = param(220.0, POSITIVE)  # Table 1: weight 220 kg
    mass_exponent: float = param(1.0, NON_NEGATIVE)
    slope_gain: float = param(3.0, NON_NEGATIVE)
    cog_pole_gain: float = param(1.0, NON_NEGATIVE)
    # math.inf disables the pole shift
    pole_shift_friction: float = param(0.5, Real(0.0, low_open=True, allow_inf=True))
    max_pole_fraction: float = param(0.4, Real(0.0, 0.5, low_open=True, high_open=True))
    slip_ratio_base: float = param(0.03, _UNIT_HALF_OPEN)
    slip_ratio_grade_gain: float = param(0.15, NON_NEGATIVE)
    max_slip_ratio: float = param(0.15, _UNIT_HALF_OPEN)
    patches: tuple[SoilPatch, ...] = param(
        (), Vector(InstanceOf(SoilPatch, example=_example_patch))
    )

    @classmethod
    def none(cls) -> HiddenSlipLaw:
        """The ideal, slip-free law: ICR ``(B/2, -B/2, 0)`` and slip ratio 0 everywhere."""
        return cls(
            base_shift_m=0.0,
            turning_shift_m=0.0,
            lateral_accel_shift_m=0.0,
            cog_pole_gain=0.0,
            pole_shift_friction=math.inf,
            slip_ratio_base=0.0,
            slip_ratio_grade_gain=0.0,
        )

    def soil_scale(self, x_m: float, y_m: float) -> float:
        """Product of the scales of the patches containing (x, y); 1 outside all patches."""
        scale = 1.0
        for patch in self.patches:
            if patch.contains(x_m, y_m):
                scale *= patch.scale
        return scale

    def evaluate(
        self,
        v_sl: float,
        v_sr: float,
        *,
        pitch_rad: float,
        roll_rad: float,
        x_m: float,
        y_m: float,
        vehicle: VehicleParams,
        mass: MassProperties | None = None,
    ) -> SlipCondition:
        """ICR geometry and slip ratio at one operating point.

        Parameters
        ----------
        v_sl, v_sr : float
            Track wrapping speeds (m/s).
        pitch_rad, roll_rad : float
            Attitude of the vehicle on the terrain (rad).
        x_m, y_m : float
            World position (m), for the soil patches.
        vehicle : VehicleParams
            Geometry (B, L) and mass.
        mass : MassProperties, optional
            Precomputed ``vehicle.mass_properties()`` (the plant caches it).

        Returns
        -------
        SlipCondition
        """
        mass = vehicle.mass_properties() if mass is None else mass
        soil = self.soil_scale(x_m, y_m)
        load = (mass.mass_kg / self.reference_mass_kg) ** self.mass_exponent
        v_mean = 0.5 * (v_sl + v_sr)
        a_lat = v_mean * (v_sr - v_sl) / vehicle.track_gauge_m
        direction = math.tanh(v_mean / _SIGN_SPEED_MPS)
        icr = ICR(
            *self._lateral(
                v_sl, v_sr, a_lat, soil * load * self._slope_factor(pitch_rad, roll_rad), vehicle
            ),
            self._pole(a_lat, direction, soil, mass, vehicle),
        )
        uphill = max(0.0, -math.sin(pitch_rad) * direction)
        ratio = soil * load * (self.slip_ratio_base + self.slip_ratio_grade_gain * uphill)
        return SlipCondition(icr=icr, slip_ratio=min(max(ratio, 0.0), self.max_slip_ratio))

    def _slope_factor(self, pitch_rad: float, roll_rad: float) -> float:
        cos_tilt = math.cos(pitch_rad) * math.cos(roll_rad)
        return 1.0 + self.slope_gain * math.sqrt(max(0.0, 1.0 - cos_tilt * cos_tilt))

    def _lateral(
        self, v_sl: float, v_sr: float, a_lat: float, scale: float, vehicle: VehicleParams
    ) -> tuple[float, float]:
        rho_abs = abs(v_sl - v_sr) / math.hypot(v_sl + v_sr, _RHO_EPS_MPS)
        shape = (
            self.base_shift_m
            + self.turning_shift_m
            * math.tanh(rho_abs / self.turning_ratio_scale) ** self.turning_exponent
            + self.lateral_accel_shift_m * math.tanh(abs(a_lat) / self.lateral_accel_scale_mps2)
        )
        shift = min(scale * shape, self.max_shift_m)
        # w > 0 when the left track is the slower (inner) one, in either driving direction.
        w = (abs(v_sr) - abs(v_sl)) / (abs(v_sl) + abs(v_sr) + _RHO_EPS_MPS)
        half = vehicle.half_gauge_m
        return (
            half + shift * (1.0 - self.outer_track_asymmetry * w),
            -half - shift * (1.0 + self.outer_track_asymmetry * w),
        )

    def _pole(
        self,
        a_lat: float,
        direction: float,
        soil: float,
        mass: MassProperties,
        vehicle: VehicleParams,
    ) -> float:
        length = vehicle.contact_length_m
        shift = (
            soil * direction * length * abs(a_lat) / (2.0 * self.pole_shift_friction * GRAVITY_MPS2)
        )
        x_max = self.max_pole_fraction * length
        return min(max(self.cog_pole_gain * float(mass.cog_m[0]) + shift, -x_max), x_max)


@dataclass(frozen=True, kw_only=True)
class TrackResistance(Validated):
    """Coefficients of the steady-state load-torque estimate (module docstring).

    Parameters
    ----------
    rolling_resistance : float
        f, rolling resistance coefficient of a track on compacted orchard soil, >= 0.
        Assumption (0.05-0.1 is typical for tracks on firm soil); the paper gives none.
    max_turning_resistance : float
        mu_max of Nikitin's turning-resistance formula (Sec. 2.1.1 derives mu from mu_max), >= 0.
        Assumption for firm soil.
    """

    rolling_resistance: float = param(0.08, NON_NEGATIVE)
    max_turning_resistance: float = param(0.5, NON_NEGATIVE)


class KinematicSlipPlant:
    """Truth plant: Eq. 4 kinematics (RK4) with the :class:`HiddenSlipLaw` (see module docstring).

    Parameters
    ----------
    vehicle : VehicleParams
        Geometry and mass (payload included).
    terrain : Terrain
        Ground truth under the vehicle; ``resting_pose(x, y, theta, vehicle) -> (z, pitch, roll)``
        (the footprint plane fit behind ``Terrain.attitude``) gives z, pitch and roll.
    slip_law : HiddenSlipLaw
        Ground-truth slip; ``HiddenSlipLaw.none()`` for the ideal vehicle.
    substep_s : float
        RK4 step (s), in (0, 0.01] (>= 100 Hz).
    resistance : TrackResistance
        Coefficients of the load-torque estimate.
    """

    #: Label in run metadata.
    kind = "kinematic"
    #: Kinematic: the vehicle's inertia is not integrated (the actuators carry it).
    models_inertia = False

    def __init__(
        self,
        vehicle: VehicleParams,
        terrain: Terrain,
        slip_law: HiddenSlipLaw = HiddenSlipLaw(),
        substep_s: float = 0.01,
        resistance: TrackResistance = TrackResistance(),
    ) -> None:
        check("KinematicSlipPlant", "substep_s", substep_s, _SUBSTEP)
        self.vehicle = vehicle
        self.terrain = terrain
        self.slip_law = slip_law
        self.substep_s = float(substep_s)
        self.resistance = resistance
        self._mass = vehicle.mass_properties()

    def initial_state(self, pose: np.ndarray, t_s: float = 0.0) -> PlantState:
        """A resting state at ``pose = [x, y, theta]`` (m, m, rad) on the terrain."""
        x, y, theta = (float(p) for p in np.asarray(pose, dtype=float).reshape(3))
        z, pitch, roll = self._rest(x, y, theta)
        return PlantState(
            t_s=float(t_s), x_m=x, y_m=y, z_m=z, theta_rad=theta, pitch_rad=pitch, roll_rad=roll
        )

    def _rest(self, x: float, y: float, theta: float) -> tuple[float, float, float]:
        """Height under the centre, pitch and roll on the terrain (one footprint plane fit)."""
        z, pitch, roll = self.terrain.resting_pose(x, y, theta, self.vehicle)
        return float(z), float(pitch), float(roll)

    def step(self, state: PlantState, track_speeds_mps: np.ndarray, dt_s: float) -> PlantStep:
        """Advance by ``dt_s`` (s) with actual track speeds ``[v_sl, v_sr]`` (m/s), shape (2,).

        ``dt_s`` is split into equal RK4 sub-steps no longer than ``substep_s``; slip law and
        attitude are held over a sub-step.  ``state`` must come from :meth:`initial_state` or a
        previous step (its attitude is the terrain's at its pose).

        Returns
        -------
        PlantStep
            ``state`` with the body velocity ``body_velocity((1 - i) u, icr)`` of the last
            sub-step; ``icr`` the hidden law's geometry ``[y_l, y_r, x_c]`` of that sub-step (NaN
            at rest) -- the longitudinal slip ratio i acts on top of it and is not part of it;
            ``load_torque_nm`` from :meth:`load_torque`.
        """
        check("KinematicSlipPlant.step", "dt_s", dt_s, POSITIVE)
        u = np.asarray(track_speeds_mps, dtype=float).reshape(2)
        n = max(1, math.ceil(dt_s / self.substep_s - 1e-9))
        h = dt_s / n
        pose = state.pose
        z, pitch, roll = state.z_m, state.pitch_rad, state.roll_rad
        for _ in range(n):
            cond = self._condition(u, pitch, roll, pose)
            u_eff = (1.0 - cond.slip_ratio) * u
            pose = discrete_step(pose, u_eff, cond.icr, h, pitch, roll, integrator=Integrator.RK4)
            z, pitch, roll = self._rest(float(pose[0]), float(pose[1]), float(pose[2]))
        v_x, v_y, omega = body_velocity(u_eff[0], u_eff[1], cond.icr)
        new = PlantState(
            t_s=state.t_s + dt_s,
            x_m=float(pose[0]),
            y_m=float(pose[1]),
            z_m=z,
            theta_rad=float(pose[2]),
            pitch_rad=pitch,
            roll_rad=roll,
            v_x_mps=float(v_x),
            v_y_mps=float(v_y),
            omega_radps=float(omega),
        )
        at_rest = abs(u[0]) + abs(u[1]) < _REST_SPEED_MPS
        icr = np.full(3, np.nan) if at_rest else cond.icr.as_array()
        return PlantStep(state=new, load_torque_nm=self.load_torque(new, u_eff), icr=icr)

    def _condition(
        self, u: np.ndarray, pitch: float, roll: float, pose: np.ndarray
    ) -> SlipCondition:
        return self.slip_law.evaluate(
            float(u[0]),
            float(u[1]),
            pitch_rad=pitch,
            roll_rad=roll,
            x_m=float(pose[0]),
            y_m=float(pose[1]),
            vehicle=self.vehicle,
            mass=self._mass,
        )

    def load_torque(self, state: PlantState, ground_speeds_mps: np.ndarray) -> np.ndarray:
        """Steady-state load torque on the left/right sprocket (N m), shape (2,).

        Rolling resistance, grade and Nikitin turning resistance (module docstring), evaluated at
        the state's attitude and body velocity; ``ground_speeds_mps`` are the slip-reduced track
        speeds ``(1 - i) [v_sl, v_sr]`` (m/s), which set the direction of rolling resistance.
        """
        veh, res = self.vehicle, self.resistance
        weight = self._mass.mass_kg * GRAVITY_MPS2
        normal = weight * math.cos(state.pitch_rad) * math.cos(state.roll_rad)
        roll_force = (
            res.rolling_resistance
            * 0.5
            * normal
            * np.tanh(np.asarray(ground_speeds_mps, dtype=float) / _SIGN_SPEED_MPS)
        )
        grade_force = -0.5 * weight * math.sin(state.pitch_rad)
        yaw_b = state.omega_radps * veh.track_gauge_m
        # mu_t * sign(omega): Nikitin mu_max / (0.925 + 0.15 R/B) with R = |v_x / omega|, written
        # without the division so it is continuous through omega = 0 and at rest.
        mu_signed = (
            res.max_turning_resistance
            * yaw_b
            / (0.925 * abs(yaw_b) + 0.15 * abs(state.v_x_mps) + _TURN_EPS_MPS)
        )
        mu_signed = max(-res.max_turning_resistance, min(res.max_turning_resistance, mu_signed))
        moment = mu_signed * normal * veh.contact_length_m / 4.0
        differential = np.array([-1.0, 1.0]) * moment / veh.track_gauge_m
        return veh.sprocket_radius_m * (roll_force + grade_force + differential)
