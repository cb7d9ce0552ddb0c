"""Closed-loop velocity drives of the two tracks: lag, transport delay, torque and power limits.

Each track is driven by a DC servo motor through a gearbox, its driver running a closed velocity
loop (paper Sec. 2.4.1, Table 1).  Two models, per track, in sprocket (wheel-shaft) quantities:
``omega = v / r`` (rad/s), track speed v (m/s), torques T (N m).

``first_order``, an ideal velocity loop with time constant tau, acceleration capped by torque::

    v(t + h) = c + (v(t) - c) exp(-h / tau)                  exact, c = delayed command
    T = J_eff (dv/dt) / r + T_load,   |T| <= T_avail = min(T_rated, P_max r / |v|)

``dc_motor``, the Table 1 motor: I-P velocity loop, RL armature with back-EMF, gearbox n::

    T_cmd = clip(K_i int(w_ref - w) dt - K_p w, +-T_avail)   with anti-windup
    u = clip(R i_cmd + n K_e w, +-V),   i_cmd = T_cmd / (n K_t)
    L di/dt = u - R i - n K_e w  (exact ZOH),   J_eff dw/dt = n K_t i - T_load

with both closed-loop poles at ``-a``, ``a = 2.146 / tau`` (63.2 % of a step at t = tau, no
overshoot): ``K_p = 2 a J_eff``, ``K_i = a^2 J_eff``; ``J_eff = (m / 2) r^2 + n^2 J_motor``; n
the larger root of ``V = R T_rated / (n K_t) + K_e n w_rated``, ``w_rated = P_max / T_rated``
(:func:`derived_gear_ratio`).  A command acts after the transport delay D, exactly for any dt;
non-finite commands or load torques count as 0.  Drive imperfections, all off by default:
:meth:`TrackActuators.drive_reference` applies, in this order, the quantum
``u_q = q round(u / q)``, the dead-band (``u_d = 0`` if ``|u_q| < d``) and the gain mismatch
``(1 + g_s) u_d``; the sprocket adds the chordal ripple
``v_track = omega r (1 + a sin(z phi + psi_s))``, which the encoders do not see.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass
from enum import Enum

import numpy as np

from trackmpc._validate import (
    NON_NEGATIVE,
    POSITIVE,
    Choice,
    Integer,
    Maybe,
    Real,
    Validated,
    Vector,
    param,
)
from trackmpc.errors import InvalidParameterError
from trackmpc.model.vehicle import VehicleParams

__all__ = ["ActuatorConfig", "ActuatorModel", "TrackActuators", "back_emf_si", "derived_gear_ratio"]

#: a * tau for which 1 - exp(-x)(1 + x) = 1 - 1/e (critically damped 63.2 % rise at tau).
_CRITICAL_RISE = 2.1461932206205825
#: Time below which a step segment is dropped as round-off (s).
_TIME_EPS_S = 1e-12
#: Speed floor of the constant-power torque limit (rad/s at the wheel).
_SPEED_FLOOR_RADPS = 1e-9


class ActuatorModel(str, Enum):
    """Model of the track velocity loop."""

    FIRST_ORDER = "first_order"
    DC_MOTOR = "dc_motor"


@dataclass(frozen=True, kw_only=True)
class ActuatorConfig(Validated):
    """Parameters of the track drives.

    Parameters
    ----------
    model : ActuatorModel or str
        ``"first_order"`` (default) or ``"dc_motor"``.
    time_constant_s : float
        Closed-loop time constant of the velocity loop (s), > 0.  Assumption: the paper gives
        none; 0.15 s is typical of a 48 V servo driver moving half of a 220 kg vehicle.
    transport_delay_s : float
        Command transport delay (s), >= 0; Sec. 2.4.1: RS232, <= 5 ms.
    rated_torque_nm : float or None
        Torque limit at the wheel shaft (N m); None takes ``VehicleParams.rated_torque_nm``
        (Table 1: 60 N m).
    max_power_w : float or None
        Power limit at the wheel shaft (W); None takes ``VehicleParams.max_power_w``
        (Table 1: 1600 W).
    gear_ratio : float or None
        Motor / wheel speed ratio, > 0; None derives it (:func:`derived_gear_ratio`, 7.92).
    supply_voltage_v : float or None
        Drive supply voltage (V); None takes ``VehicleParams.motor_rated_voltage_v`` (48 V).
    max_substep_s : float
        Longest internal sub-step of the ``dc_motor`` model (s), > 0.
    command_quantum_mps : float
        Quantum q of the commanded track speed (m/s), >= 0; 0 = exact (module docstring:
        1 motor rpm = 0.00145 m/s).
    dead_band_mps : float
        Commands with ``|u|`` below this are driven as 0 (m/s), >= 0 (module docstring).
    gain_mismatch : (float, float)
        Relative gain errors ``(g_l, g_r)`` of the left/right drive, each in [-0.3, 0.3].
    ripple_amplitude : float
        Relative amplitude a of the chordal track-speed ripple, in [0, 0.2] (z = 10: 0.025).
    sprocket_teeth : int
        Teeth z of the drive sprocket (ripple periods per revolution), >= 3.
    ripple_phase_rad : (float, float)
        Phases ``(psi_l, psi_r)`` of the ripple (rad).
    """

    model: ActuatorModel = param(ActuatorModel.FIRST_ORDER, Choice(ActuatorModel))
    time_constant_s: float = param(0.15, POSITIVE)
    transport_delay_s: float = param(0.005, NON_NEGATIVE)  # Sec. 2.4.1 / Table 1: <= 5 ms
    rated_torque_nm: float | None = param(None, Maybe(POSITIVE, "the vehicle's"))
    max_power_w: float | None = param(None, Maybe(POSITIVE, "the vehicle's"))
    gear_ratio: float | None = param(None, Maybe(POSITIVE, "derived"))
    supply_voltage_v: float | None = param(None, Maybe(POSITIVE, "the vehicle's"))
    max_substep_s: float = param(0.002, POSITIVE)
    command_quantum_mps: float = param(0.0, NON_NEGATIVE)
    dead_band_mps: float = param(0.0, NON_NEGATIVE)
    gain_mismatch: tuple[float, float] = param((0.0, 0.0), Vector(Real(-0.3, 0.3), 2))
    ripple_amplitude: float = param(0.0, Real(0.0, 0.2))
    sprocket_teeth: int = param(10, Integer(3))
    ripple_phase_rad: tuple[float, float] = param((0.0, 0.5 * math.pi), Vector(Real(), 2))


def derived_gear_ratio(
    vehicle: VehicleParams,
    rated_torque_nm: float | None = None,
    max_power_w: float | None = None,
    supply_voltage_v: float | None = None,
) -> float:
    """Gear ratio n at which the motor reaches the wheel's rated point on the supply voltage.

    Solves ``V = R T / (n K_t) + K_e n (P / T)`` for the larger root (module docstring).

    Raises
    ------
    InvalidParameterError
        When no ratio reaches the rated point (the motor is too weak for the wheel data).
    """
    torque = vehicle.rated_torque_nm if rated_torque_nm is None else rated_torque_nm
    power = vehicle.max_power_w if max_power_w is None else max_power_w
    volts = vehicle.motor_rated_voltage_v if supply_voltage_v is None else supply_voltage_v
    k_e = back_emf_si(vehicle)
    a = k_e * power / torque
    c = vehicle.motor_resistance_ohm * torque / vehicle.motor_torque_constant_nm_per_a
    disc = volts * volts - 4.0 * a * c
    if disc < 0:
        raise InvalidParameterError(
            f"rated point T = {torque} N m, P = {power} W is not reachable with V = {volts} V: "
            "no gear ratio exists; lower the torque or power, or raise the voltage"
        )
    return (volts + math.sqrt(disc)) / (2.0 * a)


def back_emf_si(vehicle: VehicleParams) -> float:
    """Motor back-EMF constant in V s/rad (Table 1 gives V/krpm)."""
    return vehicle.motor_back_emf_v_per_krpm * 60.0 / (2.0 * math.pi * 1000.0)


class TrackActuators:
    """The two track drives; stateful (speeds, delay line, and for ``dc_motor`` current and PI).

    Parameters
    ----------
    vehicle : VehicleParams
        Sprocket radius, mass (for J_eff) and motor data (Table 1).
    config : ActuatorConfig
        Drive model and limits.

    Attributes
    ----------
    gear_ratio : float
        n, motor / wheel speed.
    inertia_kgm2 : float
        J_eff per track at the wheel shaft (kg m^2).
    rated_torque_nm, max_power_w, supply_voltage_v : float
        Resolved limits.
    """

    def __init__(self, vehicle: VehicleParams, config: ActuatorConfig = ActuatorConfig()) -> None:
        self.vehicle = vehicle
        self.config = config
        self.rated_torque_nm = float(config.rated_torque_nm or vehicle.rated_torque_nm)
        self.max_power_w = float(config.max_power_w or vehicle.max_power_w)
        self.supply_voltage_v = float(config.supply_voltage_v or vehicle.motor_rated_voltage_v)
        self.gear_ratio = float(
            config.gear_ratio
            or derived_gear_ratio(
                vehicle, self.rated_torque_nm, self.max_power_w, self.supply_voltage_v
            )
        )
        r = vehicle.sprocket_radius_m
        self.inertia_kgm2 = (
            0.5 * vehicle.mass_properties().mass_kg * r * r
            + self.gear_ratio**2 * vehicle.motor_inertia_kgm2
        )
        pole = _CRITICAL_RISE / config.time_constant_s
        self._k_p = 2.0 * pole * self.inertia_kgm2
        self._k_i = pole * pole * self.inertia_kgm2
        self._gain = 1.0 + np.asarray(config.gain_mismatch, dtype=float)
        self._shaped = (
            config.command_quantum_mps > 0.0
            or config.dead_band_mps > 0.0
            or any(config.gain_mismatch)
        )
        self._ripple = config.ripple_amplitude > 0.0
        self._ripple_phase = np.asarray(config.ripple_phase_rad, dtype=float)
        self.reset()

    # ------------------------------------------------------------------ state
    def reset(self, speeds_mps: np.ndarray | tuple[float, float] = (0.0, 0.0)) -> None:
        """Rest the drives at ``speeds_mps`` (m/s), shape (2,), holding that speed as command."""
        v = _finite_or_zero(speeds_mps)
        self._t = 0.0
        self._omega = v / self.vehicle.sprocket_radius_m
        self._current = np.zeros(2)
        # I-P: the integral that holds the initial speed with no load.
        self._integral = self._k_p * self._omega / self._k_i
        self._delay: deque[tuple[float, np.ndarray]] = deque([(-math.inf, v)])
        self._torque = np.zeros(2)
        self._angle = np.zeros(2)  # sprocket angle (rad), for the ripple

    def drive_reference(self, command_mps: np.ndarray | tuple[float, float]) -> np.ndarray:
        """The speed reference the drives regulate to for a command (m/s), shape (2,):
        quantisation, dead-band and gain mismatch of the module docstring, in that order."""
        u = _finite_or_zero(command_mps)
        if not self._shaped:
            return u
        cfg = self.config
        if cfg.command_quantum_mps > 0.0:
            u = cfg.command_quantum_mps * np.round(u / cfg.command_quantum_mps)
        if cfg.dead_band_mps > 0.0:
            u = np.where(np.abs(u) < cfg.dead_band_mps, 0.0, u)
        return u * self._gain

    @property
    def speeds_mps(self) -> np.ndarray:
        """Actual track wrapping speeds ``[v_sl, v_sr]`` (m/s), shape (2,), the chordal ripple
        included."""
        v = self._omega * self.vehicle.sprocket_radius_m
        if not self._ripple:
            return v
        cfg = self.config
        return v * (
            1.0
            + cfg.ripple_amplitude * np.sin(cfg.sprocket_teeth * self._angle + self._ripple_phase)
        )

    @property
    def sprocket_speeds_mps(self) -> np.ndarray:
        """Sprocket pitch speeds ``omega r`` (m/s), shape (2,): what the sprocket encoders see."""
        return self._omega * self.vehicle.sprocket_radius_m

    @property
    def torque_nm(self) -> np.ndarray:
        """Mean wheel-shaft drive torque over the last step (N m), shape (2,)."""
        return self._torque.copy()

    @property
    def current_a(self) -> np.ndarray:
        """Armature currents (A), shape (2,); zeros for the ``first_order`` model."""
        return self._current.copy()

    # ------------------------------------------------------------------ stepping
    def step(self, command_mps: np.ndarray, load_torque_nm: np.ndarray, dt_s: float) -> np.ndarray:
        """Advance the drives by ``dt_s`` seconds.

        Parameters
        ----------
        command_mps : ndarray, shape (2,)
            Track speed set-points ``[v_sl, v_sr]`` (m/s) given now; they act after the delay.
        load_torque_nm : ndarray, shape (2,)
            Load torque on each sprocket (N m), positive against forward motion, held over the step.
        dt_s : float
            Step (s), > 0.

        Returns
        -------
        ndarray, shape (2,)
            Actual track wrapping speeds at the end of the step (m/s).
        """
        if not (math.isfinite(dt_s) and dt_s > 0):
            raise InvalidParameterError(
                f"TrackActuators.step dt_s = {dt_s!r} is not allowed: it "
                "must be a finite number > 0"
            )
        self._delay.append(
            (self._t + self.config.transport_delay_s, self.drive_reference(command_mps))
        )
        load = _finite_or_zero(load_torque_nm)
        t_end = self._t + dt_s
        impulse = np.zeros(2)
        omega_before = self._omega
        for t0, t1, command in self._segments(t_end):
            h = t1 - t0
            impulse += h * self._advance(command / self.vehicle.sprocket_radius_m, load, h)
        self._torque = impulse / dt_s
        self._t = t_end
        if self._ripple:  # trapezoidal sprocket angle: the ripple's phase only
            self._angle = self._angle + 0.5 * dt_s * (omega_before + self._omega)
        return self.speeds_mps

    def _segments(self, t_end: float) -> list[tuple[float, float, np.ndarray]]:
        """Split [t, t_end] where the delayed command switches; drop commands already replaced."""
        while len(self._delay) > 1 and self._delay[1][0] <= self._t + _TIME_EPS_S:
            self._delay.popleft()
        segments, start = [], self._t
        entries = list(self._delay)
        for k, (_, command) in enumerate(entries):
            stop = entries[k + 1][0] if k + 1 < len(entries) else t_end
            stop = min(stop, t_end)
            if stop - start > _TIME_EPS_S:
                segments.append((start, stop, command))
                start = stop
            if stop >= t_end:
                break
        return segments

    def _available_torque(self, omega: np.ndarray) -> np.ndarray:
        """min(T_rated, P_max / |w|) at wheel speed w (rad/s), shape (2,)."""
        return np.minimum(
            self.rated_torque_nm, self.max_power_w / np.maximum(np.abs(omega), _SPEED_FLOOR_RADPS)
        )

    def _advance(self, omega_ref: np.ndarray, load: np.ndarray, h: float) -> np.ndarray:
        """Advance by h with a constant reference; return the mean drive torque (N m)."""
        if self.config.model is ActuatorModel.FIRST_ORDER:
            return self._advance_first_order(omega_ref, load, h)
        n = max(1, math.ceil(h / self.config.max_substep_s - 1e-9))
        torque = np.zeros(2)
        for _ in range(n):
            torque += self._advance_dc(omega_ref, load, h / n)
        return torque / n

    def _advance_first_order(self, omega_ref: np.ndarray, load: np.ndarray, h: float) -> np.ndarray:
        """The exact lag, capped by the available torque (module docstring), track by track in
        Python floats: the same IEEE operations as the array form ``lagged = c + (w - c) e``,
        ``needed = J (lagged - w) / h + T_load``, ``clip(needed, +-min(T_rated, P / |w|))``, at
        a fraction of the cost of NumPy calls on 2-element arrays (the simulator's hot path)."""
        decay = math.exp(-h / self.config.time_constant_s)
        inertia, rated, power = self.inertia_kgm2, self.rated_torque_nm, self.max_power_w
        omegas, torques = [], []
        for w, ref, ld in zip(self._omega.tolist(), omega_ref.tolist(), load.tolist()):
            lagged = ref + (w - ref) * decay
            needed = inertia * (lagged - w) / h + ld
            limit = min(rated, power / max(abs(w), _SPEED_FLOOR_RADPS))
            torque = min(max(needed, -limit), limit)
            omegas.append(lagged if torque == needed else w + h * (torque - ld) / inertia)
            torques.append(torque)
        self._omega = np.array(omegas)
        return np.array(torques)

    def _advance_dc(self, omega_ref: np.ndarray, load: np.ndarray, h: float) -> np.ndarray:
        veh = self.vehicle
        error = omega_ref - self._omega
        limit = self._available_torque(self._omega)
        unsat = self._k_i * self._integral - self._k_p * self._omega
        torque_cmd = np.clip(unsat, -limit, limit)
        i_cmd = torque_cmd / (self.gear_ratio * veh.motor_torque_constant_nm_per_a)
        emf = self.gear_ratio * back_emf_si(veh) * self._omega
        wanted = veh.motor_resistance_ohm * i_cmd + emf
        volts = np.clip(wanted, -self.supply_voltage_v, self.supply_voltage_v)
        # Anti-windup: no integration while the torque or the voltage limit holds the output
        # back in the direction the error pushes.
        held = (torque_cmd != unsat) | (volts != wanted)
        winding = held & (np.sign(error) == np.sign(unsat))
        self._integral = self._integral + np.where(winding, 0.0, h * error)
        i_inf = (volts - emf) / veh.motor_resistance_ohm
        tau_e = veh.motor_inductance_h / veh.motor_resistance_ohm
        decay = math.exp(-h / tau_e)
        i_mean = i_inf + (self._current - i_inf) * (tau_e / h) * (1.0 - decay)
        self._current = i_inf + (self._current - i_inf) * decay
        torque = self.gear_ratio * veh.motor_torque_constant_nm_per_a * i_mean
        self._omega = self._omega + h * (torque - load) / self.inertia_kgm2
        return torque


def _finite_or_zero(values: np.ndarray | tuple[float, float]) -> np.ndarray:
    """A float copy, shape (2,), with non-finite entries replaced by 0 (safety fallback)."""
    a = np.asarray(values, dtype=float).reshape(2).copy()
    a[~np.isfinite(a)] = 0.0
    return a
