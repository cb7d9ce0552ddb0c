"""Actuator limits derived from the steady-turning dynamics (paper Eqs. 1-2 and 23-25).

Steady turning on flat ground (Eq. 2, read with Wong's theory of skid steering, *Theory of
Ground Vehicles*, ch. 7), for a turn of radius R (m) at speed v (m/s), left turn R > 0::

    F_G   = m v^2 / R                              centrifugal force at the CoG
    s0    = c1 + L F_Gy / (2 mu m g)               longitudinal shift of the turning poles
    F_Gy  = F_G R / sqrt(R^2 + s0^2),  F_Gx = F_G s0 / sqrt(R^2 + s0^2)
    F_r   = f m g / 2                              rolling resistance of each track
    M_r   = mu m g L / 4                           turning-resistance moment (uniform pressure)
    mu    = mu_max / (0.925 + 0.15 R / B)          Nikitin's empirical turning resistance
    F_x,outer = F_r + F_Gx / 2 + (M_r - F_Gx c2 - F_Gy s0) / B
    F_x,inner = F_r + F_Gx / 2 - (M_r - F_Gx c2 - F_Gy s0) / B

(the inner track brakes when F_x,inner < 0; straight running is the limit R -> inf).  Torque
demand (Eq. 23): ``T = F r / (eta_e i_o)``, with eta_e = i_o = 1 by default since Table 1 gives
power and torque *at the wheel shaft* (T is the sprocket torque).  Speed bound (Eq. 24), the
constant-power region of the motor::

    v_s <= 9550 pi r P_max[kW] / (30 k_p T_x)       ( = r P_max / (k_p T_x) in SI units )

and, in the constant-torque region, T_x <= T_rated / k_p.  Acceleration bound (Eq. 25, adhesion;
phi = 0.55 measured at the test site, Table 2): ``a <= phi g - (F_xl + F_xr) / m``, so
``dv_s,max = a_max Ts``; also the torque bound ``a <= (2 T_rated / r - sum F_x) / (delta m)``,
as the motors may saturate before the tracks slip.  :func:`derive_limits` combines them; the
controller defaults stay at Table 2 (+-0.6 m/s, 0.1 m/s per 100 ms) and a scenario can ask for
the derived ones.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from trackmpc._validate import POSITIVE, Real, Validated, param
from trackmpc.model.vehicle import GRAVITY_MPS2, VehicleParams

__all__ = [
    "DynamicsLimitParams",
    "InputLimits",
    "VIOLATION_TOL_MPS",
    "command_violations",
    "enforce",
    "LimitDerivation",
    "TrackForces",
    "derive_limits",
    "steady_turn_forces",
    "table2_limits",
]


@dataclass(frozen=True, kw_only=True)
class InputLimits(Validated):
    """Amplitude (Eq. 21) and increment (Eq. 22) limits of the track speed commands.

    Parameters
    ----------
    max_speed_mps : float
        Track speed limit (m/s); Table 2: 0.6 m/s.
    max_increment_mps : float
        Largest change of a track speed command per control period (m/s); Table 2: 0.1 m/s.
    """

    max_speed_mps: float = param(0.6, POSITIVE)  # Table 2
    max_increment_mps: float = param(0.1, POSITIVE)  # Table 2, per 100 ms control period


#: Round-off allowance when a command is checked against the limits (m/s).
VIOLATION_TOL_MPS = 1e-9


def _clip(x: float, low: float, high: float) -> float:
    """``np.clip(x, low, high)`` of finite floats with *array* bounds, as :func:`enforce`'s
    increment clip has them: ``x`` is kept only when strictly inside, so -0.0 clipped at a bound
    of +0.0 is +0.0 (Python's ``max`` keeps -0.0).  With non-zero bounds, as the amplitude clip
    has them (``InputLimits`` are > 0), scalar and array bounds give the same."""
    x = x if x > low else low
    return x if x < high else high


def enforce(u: np.ndarray, last: np.ndarray, limits: InputLimits) -> np.ndarray:
    """The one command-shaping rule: ``u`` clipped to one increment from ``last`` (Eq. 22), then
    to the amplitude limit (Eq. 21); non-finite entries of ``u`` keep ``last``.

    If ``last`` itself lies outside the amplitude limits, the amplitude limit wins.  Every
    controller's command passes through here
    (:func:`trackmpc.control.supervisor.screen.rate_limit`).
    """
    v, dv = limits.max_speed_mps, limits.max_increment_mps
    if (
        type(u) is np.ndarray
        and type(last) is np.ndarray
        and u.shape == (2,) == last.shape
        and u.dtype == np.float64 == last.dtype
        and v > 0.0
    ):
        # one command (every control step): the same clips on floats, without NumPy's
        # per-call overhead; a non-finite ``last`` takes the array path (NaN bounds)
        l0, l1 = float(last[0]), float(last[1])
        if math.isfinite(l0) and math.isfinite(l1):
            u0, u1 = float(u[0]), float(u[1])
            u0 = u0 if math.isfinite(u0) else l0
            u1 = u1 if math.isfinite(u1) else l1
            return np.array(
                [
                    _clip(_clip(u0, l0 - dv, l0 + dv), -v, v),
                    _clip(_clip(u1, l1 - dv, l1 + dv), -v, v),
                ]
            )
    u = np.where(np.isfinite(u), u, last)
    return np.clip(np.clip(u, last - dv, last + dv), -v, v)


def command_violations(
    commands: np.ndarray,
    limits: InputLimits,
    initial: np.ndarray | None = None,
    tol: float = VIOLATION_TOL_MPS,
) -> np.ndarray:
    """The one violation rule: which commands break Eq. 21, Eq. 22 or are non-finite.

    Parameters
    ----------
    commands : ndarray, shape (n, 2)
        Successive track speed commands (m/s).
    limits : InputLimits
    initial : ndarray, shape (2,), optional
        The command before the first one (default: at rest, 0).
    tol : float
        Round-off allowance (m/s).

    Returns
    -------
    ndarray of bool, shape (n,)
        True where a command is non-finite, above the amplitude limit or more than one increment
        from the previous command.  Stops are not exempt (the supervisor rate-limits them too)
        and the OCP's slack is no excuse (the command is clipped after the solve).
    """
    u = np.asarray(commands, dtype=float).reshape(-1, 2)
    start = np.zeros((1, 2)) if initial is None else np.asarray(initial, dtype=float).reshape(1, 2)
    du = np.diff(np.vstack([start, u]), axis=0)
    with np.errstate(invalid="ignore"):
        return (
            ~np.all(np.isfinite(u), axis=1)
            | np.any(np.abs(u) > limits.max_speed_mps + tol, axis=1)
            | np.any(np.abs(du) > limits.max_increment_mps + tol, axis=1)
        )


def table2_limits() -> InputLimits:
    """The paper's limits, Table 2."""
    return InputLimits()


@dataclass(frozen=True, kw_only=True)
class DynamicsLimitParams(Validated):
    """Coefficients of the constraint derivation (Sec. 2.3.3).

    Parameters
    ----------
    adhesion_coefficient : float
        phi = 0.55, measured at the test site (Table 2).
    rolling_resistance_coefficient : float
        f; 0.06 is a typical value for tracks on firm soil (Wong, Table 7.x); an assumption.
    max_turn_resistance_coefficient : float
        mu_max of Nikitin's formula; 0.6 is typical of firm soil (Wong); an assumption.
    transmission_efficiency, transmission_ratio : float
        eta_e and i_o of Eq. 23; 1 because Table 1's torque and power are at the wheel shaft.
    protection_coefficient : float
        k_p of Eq. 24 (>= 1), the margin kept below the motor's rating.
    rotational_mass_coefficient : float
        delta of Eq. 1 (rotating masses of the drive train), 1.05 (assumption).
    """

    adhesion_coefficient: float = param(0.55, POSITIVE)  # Table 2
    rolling_resistance_coefficient: float = param(0.06, POSITIVE)
    max_turn_resistance_coefficient: float = param(0.6, POSITIVE)
    transmission_efficiency: float = param(1.0, POSITIVE)
    transmission_ratio: float = param(1.0, POSITIVE)
    protection_coefficient: float = param(1.0, Real(1.0))  # Eq. 24: k_p >= 1
    rotational_mass_coefficient: float = param(1.05, POSITIVE)


@dataclass(frozen=True, kw_only=True)
class TrackForces:
    """Steady-turning forces of Eq. 2 (N, N m, m); left/right for a turn of signed radius."""

    f_xl_n: float
    f_xr_n: float
    rolling_resistance_n: float
    turning_moment_nm: float
    turn_resistance_coefficient: float
    s0_m: float
    f_gx_n: float
    f_gy_n: float


def steady_turn_forces(
    vehicle: VehicleParams,
    speed_mps: float,
    radius_m: float,
    params: DynamicsLimitParams | None = None,
) -> TrackForces:
    """Longitudinal track forces in a steady turn (Eq. 2), see the module docstring.

    Parameters
    ----------
    vehicle : VehicleParams
        Includes the payload (mass and CoG offsets c1 = x, c2 = y of the combined CoG).
    speed_mps : float
        Forward speed v (m/s), >= 0.
    radius_m : float
        Signed turn radius (m); positive = left turn, ``math.inf`` = straight.
    """
    p = params if params is not None else DynamicsLimitParams()
    if not (math.isfinite(speed_mps) and speed_mps >= 0):
        raise ValueError(f"speed_mps = {speed_mps!r} is not allowed: it must be finite and >= 0")
    if radius_m == 0 or math.isnan(radius_m):
        raise ValueError(
            f"radius_m = {radius_m!r} is not allowed: it must be non-zero "
            "(use math.inf for straight running)"
        )
    props = vehicle.mass_properties()
    m, g = props.mass_kg, GRAVITY_MPS2
    c1, c2 = float(props.cog_m[0]), float(props.cog_m[1])
    b, length = vehicle.track_gauge_m, vehicle.contact_length_m
    f_r = p.rolling_resistance_coefficient * m * g / 2.0
    if math.isinf(radius_m):
        return TrackForces(
            f_xl_n=f_r,
            f_xr_n=f_r,
            rolling_resistance_n=f_r,
            turning_moment_nm=0.0,
            turn_resistance_coefficient=0.0,
            s0_m=c1,
            f_gx_n=0.0,
            f_gy_n=0.0,
        )
    r_abs = abs(radius_m)
    mu = p.max_turn_resistance_coefficient / (0.925 + 0.15 * r_abs / b)  # Nikitin (Wong)
    f_g = m * speed_mps**2 / r_abs
    # s0 depends on F_Gy which depends on s0; two fixed-point passes converge (s0 << R).
    s0 = c1
    f_gx, f_gy = 0.0, f_g
    for _ in range(3):
        hyp = math.hypot(r_abs, s0)
        f_gy, f_gx = f_g * r_abs / hyp, f_g * s0 / hyp
        s0 = c1 + length * f_gy / (2.0 * mu * m * g)
    m_r = mu * m * g * length / 4.0
    lateral_c2 = c2 if radius_m > 0 else -c2  # c2 measured towards the turn centre
    delta = (m_r - f_gx * lateral_c2 - f_gy * s0) / b
    outer = f_r + 0.5 * f_gx + delta
    inner = f_r + 0.5 * f_gx - delta
    f_xl, f_xr = (inner, outer) if radius_m > 0 else (outer, inner)
    return TrackForces(
        f_xl_n=f_xl,
        f_xr_n=f_xr,
        rolling_resistance_n=f_r,
        turning_moment_nm=m_r,
        turn_resistance_coefficient=mu,
        s0_m=s0,
        f_gx_n=f_gx,
        f_gy_n=f_gy,
    )


@dataclass(frozen=True, kw_only=True)
class LimitDerivation:
    """Result of :func:`derive_limits`: the bounds and every intermediate value.

    Attributes
    ----------
    limits : InputLimits
        The derived amplitude and increment limits (the smaller of the bounds below).
    forces : TrackForces
    torque_demand_nm : tuple of float
        Eq. 23 for the left and right track.
    torque_feasible : bool
        Whether the rated torque (over k_p) covers the larger demand.
    power_speed_bound_mps : float
        Eq. 24.
    adhesion_accel_mps2, torque_accel_mps2 : float
        Eq. 25 and the motor-torque bound on the acceleration.
    """

    limits: InputLimits
    forces: TrackForces
    torque_demand_nm: tuple[float, float]
    torque_feasible: bool
    power_speed_bound_mps: float
    adhesion_accel_mps2: float
    torque_accel_mps2: float


def derive_limits(
    vehicle: VehicleParams,
    speed_mps: float,
    radius_m: float,
    params: DynamicsLimitParams | None = None,
) -> LimitDerivation:
    """Amplitude and increment limits from the motor and adhesion (Eqs. 23-25).

    The speed is evaluated at the operating point ``(speed_mps, radius_m)`` whose forces set the
    torque demand.  The increment is ``min(adhesion, torque) acceleration x control period``.
    """
    p = params if params is not None else DynamicsLimitParams()
    forces = steady_turn_forces(vehicle, speed_mps, radius_m, p)
    r = vehicle.sprocket_radius_m
    scale = r / (p.transmission_efficiency * p.transmission_ratio)
    t_l, t_r = forces.f_xl_n * scale, forces.f_xr_n * scale  # Eq. 23
    t_x = max(abs(t_l), abs(t_r))
    p_kw = vehicle.max_power_w / 1000.0
    v_power = 9550.0 * math.pi * r * p_kw / (30.0 * p.protection_coefficient * t_x)  # Eq. 24
    props = vehicle.mass_properties()
    m = props.mass_kg
    sum_fx = forces.f_xl_n + forces.f_xr_n
    a_adhesion = p.adhesion_coefficient * GRAVITY_MPS2 - sum_fx / m  # Eq. 25
    a_torque = (2.0 * vehicle.rated_torque_nm / (p.protection_coefficient * r) - sum_fx) / (
        p.rotational_mass_coefficient * m
    )
    a_max = max(min(a_adhesion, a_torque), 1e-6)
    limits = InputLimits(max_speed_mps=v_power, max_increment_mps=a_max * vehicle.control_period_s)
    return LimitDerivation(
        limits=limits,
        forces=forces,
        torque_demand_nm=(t_l, t_r),
        torque_feasible=t_x <= vehicle.rated_torque_nm / p.protection_coefficient,
        power_speed_bound_mps=v_power,
        adhesion_accel_mps2=a_adhesion,
        torque_accel_mps2=a_torque,
    )
