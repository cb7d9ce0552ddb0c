"""ICR kinematics of a skid-steered tracked vehicle, planar (paper Eq. 3) and terrain-aware (Eq. 4).

This module is the single definition of the kinematic model.  The NMPC prediction model, the
Levenberg-Marquardt slip estimator and the kinematic plant all call it; it evaluates on NumPy
arrays and on CasADi symbols (``SX``/``MX``) alike.

Inputs ``u = [v_sl, v_sr]`` are the track wrapping speeds (m/s), pose ``[x, y, theta]`` is the
world position (m, X east, Y north) and heading (rad), pitch ``beta`` and roll ``gamma`` (rad,
Z-Y-X order).  The ICR geometry is ``y_l > 0 > y_r`` (lateral positions of the left/right track
ICRs, m) and ``x_c`` (longitudinal position of the body ICR, m), ``d = y_l - y_r``::

    v_x = (y_l v_sr - y_r v_sl) / d
    v_y = x_c (v_sl - v_sr) / d          (= -x_c * omega)
    omega = (v_sr - v_sl) / d

    xdot     = cos(th) cos(b) v_x + (cos(th) sin(b) sin(g) - sin(th) cos(g)) v_y
    ydot     = sin(th) cos(b) v_x + (sin(th) sin(b) sin(g) + cos(th) cos(g)) v_y
    thetadot = omega

With beta = gamma = 0 this is the planar model of Eq. 3; with the ideal geometry
``y_l = B/2, y_r = -B/2, x_c = 0`` it is the differential drive.  The rotation is the first two
rows of R_z(theta) R_y(beta) R_x(gamma) applied to the body velocity (v_x, v_y, 0): the world
horizontal velocity of a vehicle whose body velocity lies in its own (tilted) x-y plane.

Discretisation: forward Euler (Eq. 13, the paper's choice for the NMPC) or classical RK4.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import Enum
from typing import Any

import casadi as ca
import numpy as np

__all__ = [
    "ICR",
    "Integrator",
    "body_to_world",
    "body_velocity",
    "discrete_step",
    "pose_rate",
    "pose_rate_expr",
    "track_speeds_for",
    "wrap_angle",
]


class Integrator(str, Enum):
    """Time discretisation of the kinematic model."""

    EULER = "euler"  # Eq. 13
    RK4 = "rk4"


_SYMBOLIC = (ca.SX, ca.MX, ca.DM)


def _is_symbolic(*values: Any) -> bool:
    # a plain loop: this runs several times per control step (no generator overhead)
    for v in values:
        if isinstance(v, _SYMBOLIC):
            return True
    return False


def _ops(*values: Any) -> Any:
    """The math namespace for the arguments: CasADi for symbols, ``math`` for Python floats
    (the per-step scalar path: no array overhead), NumPy otherwise."""
    if _is_symbolic(*values):
        return ca
    for v in values:
        if type(v) is not float:
            return np
    return math


@dataclass(frozen=True)
class ICR:
    """Instantaneous-centre-of-rotation geometry of the tracks (body frame, metres).

    Parameters
    ----------
    y_l : float
        Lateral position of the left track's ICR, > 0 (ideal +B/2).
    y_r : float
        Lateral position of the right track's ICR, < y_l (ideal -B/2).
    x_c : float
        Longitudinal position of the vehicle ICR (ideal 0).

    Notes
    -----
    Numeric values (scalars or arrays of equal shape) are checked (finite, ``y_l > y_r``); CasADi
    symbols are accepted unchecked so the same type describes the geometry inside the NMPC and
    the estimator.
    """

    y_l: Any
    y_r: Any
    x_c: Any = 0.0

    def __post_init__(self) -> None:
        if _is_symbolic(self.y_l, self.y_r, self.x_c):
            return
        values = {"y_l": self.y_l, "y_r": self.y_r, "x_c": self.x_c}
        for name, value in values.items():
            try:
                finite = bool(np.all(np.isfinite(np.asarray(value, dtype=float))))
            except (TypeError, ValueError):
                finite = False
            if not finite:
                raise ValueError(
                    f"ICR.{name} = {value!r} is not allowed: it must be a finite number"
                )
        if not np.all(np.asarray(self.y_l, dtype=float) > np.asarray(self.y_r, dtype=float)):
            raise ValueError(
                f"ICR(y_l={self.y_l}, y_r={self.y_r}) is not allowed: y_l must be greater than y_r "
                "(the left track ICR lies left of the right one)"
            )

    @classmethod
    def trusted(cls, y_l: Any, y_r: Any, x_c: Any) -> ICR:
        """An ICR from values already known to be finite with ``y_l > y_r`` (the slip map's
        projection guarantees it), without the checks: the per-step path."""
        icr = object.__new__(cls)
        object.__setattr__(icr, "y_l", y_l)
        object.__setattr__(icr, "y_r", y_r)
        object.__setattr__(icr, "x_c", x_c)
        return icr

    @classmethod
    def ideal(cls, track_gauge_m: float) -> ICR:
        """The slip-free geometry: ICRs on the track centre lines, ``(+B/2, -B/2, 0)``."""
        if not (math.isfinite(track_gauge_m) and track_gauge_m > 0):
            raise ValueError(
                f"track_gauge_m = {track_gauge_m!r} is not allowed: it must be a finite number > 0"
            )
        return cls.trusted(0.5 * track_gauge_m, -0.5 * track_gauge_m, 0.0)

    @property
    def spread(self) -> Any:
        """d = y_l - y_r, the effective track gauge (m)."""
        return self.y_l - self.y_r

    def as_array(self) -> np.ndarray:
        """``[y_l, y_r, x_c]`` as a float array, shape (3,)."""
        return np.array([float(self.y_l), float(self.y_r), float(self.x_c)])


def body_velocity(v_sl: Any, v_sr: Any, icr: ICR) -> tuple[Any, Any, Any]:
    """Body-frame velocity ``(v_x, v_y, omega)`` for track speeds ``v_sl, v_sr`` (Eq. 3 right
    factor).

    Works element-wise on NumPy arrays and on CasADi expressions.
    """
    d = icr.y_l - icr.y_r
    v_x = (icr.y_l * v_sr - icr.y_r * v_sl) / d
    v_y = icr.x_c * (v_sl - v_sr) / d
    omega = (v_sr - v_sl) / d
    return v_x, v_y, omega


def track_speeds_for(v_x: Any, omega: Any, icr: ICR) -> tuple[Any, Any]:
    """Invert :func:`body_velocity`: track speeds that give forward speed ``v_x`` and yaw rate
    ``omega``.

    ``v_sl = v_x - y_l omega``, ``v_sr = v_x - y_r omega`` (Eq. 3 inverted); with the ideal
    geometry this is the paper's feed-forward of Eqs. 9-10.
    """
    return v_x - icr.y_l * omega, v_x - icr.y_r * omega


def pose_rate_expr(
    theta: Any, v_sl: Any, v_sr: Any, icr: ICR, pitch: Any = 0.0, roll: Any = 0.0
) -> tuple[Any, Any, Any]:
    """Pose derivative ``(xdot, ydot, thetadot)`` as separate expressions (Eq. 4).

    This is the one place the kinematic equation is written.  Arguments broadcast element-wise.
    """
    m = _ops(theta, v_sl, v_sr, icr.y_l, icr.y_r, icr.x_c, pitch, roll)
    v_x, v_y, omega = body_velocity(v_sl, v_sr, icr)
    ct, st = m.cos(theta), m.sin(theta)
    cb, sb = m.cos(pitch), m.sin(pitch)
    cg, sg = m.cos(roll), m.sin(roll)
    xdot = ct * cb * v_x + (ct * sb * sg - st * cg) * v_y
    ydot = st * cb * v_x + (st * sb * sg + ct * cg) * v_y
    return xdot, ydot, omega


def pose_rate(pose: Any, u: Any, icr: ICR, pitch: Any = 0.0, roll: Any = 0.0) -> Any:
    """Time derivative of the pose ``[x, y, theta]`` (Eq. 4; Eq. 3 when pitch = roll = 0).

    Parameters
    ----------
    pose : array_like, shape (3,)
        ``[x, y, theta]`` in m, m, rad (only theta enters).
    u : array_like, shape (2,)
        Track wrapping speeds ``[v_sl, v_sr]`` (m/s).
    icr : ICR
        Track ICR geometry.
    pitch, roll : float
        Pitch beta and roll gamma (rad).

    Returns
    -------
    ndarray, shape (3,)
        ``[xdot, ydot, thetadot]`` (m/s, m/s, rad/s); a CasADi column if any input is symbolic.
    """
    if _is_symbolic(pose, u, icr.y_l, icr.y_r, icr.x_c, pitch, roll):
        return ca.vertcat(*pose_rate_expr(pose[2], u[0], u[1], icr, pitch, roll))
    pose = np.asarray(pose, dtype=float)
    u = np.asarray(u, dtype=float)
    return np.array(pose_rate_expr(pose[2], u[0], u[1], icr, pitch, roll), dtype=float)


def discrete_step(
    pose: Any,
    u: Any,
    icr: ICR,
    dt_s: Any,
    pitch: Any = 0.0,
    roll: Any = 0.0,
    integrator: Integrator = Integrator.EULER,
) -> Any:
    """Advance the pose by ``dt_s`` seconds with inputs, geometry and attitude held constant.

    ``EULER`` is Eq. 13, ``xi_{k+1} = xi_k + f(xi_k, u_k) Ts``; ``RK4`` is the classical
    fourth-order Runge-Kutta step.  Returns the same kind (NumPy / CasADi) as the inputs.
    """
    if (
        type(icr.y_l) is float
        and type(icr.y_r) is float
        and type(icr.x_c) is float
        and not _is_symbolic(pose, u, pitch, roll)
        and np.ndim(pitch) == 0
        and np.ndim(roll) == 0
        and np.size(pose) == 3
    ):
        return _discrete_step_scalar(pose, u, icr, dt_s, pitch, roll, Integrator(integrator))

    def f(p: Any) -> Any:
        return pose_rate(p, u, icr, pitch, roll)

    if Integrator(integrator) is Integrator.EULER:
        return pose + dt_s * f(pose)
    k1 = f(pose)
    k2 = f(pose + 0.5 * dt_s * k1)
    k3 = f(pose + 0.5 * dt_s * k2)
    k4 = f(pose + dt_s * k3)
    return pose + (dt_s / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)


def _discrete_step_scalar(
    pose: Any, u: Any, icr: ICR, dt_s: float, pitch: Any, roll: Any, integrator: Integrator
) -> np.ndarray:
    """:func:`discrete_step` for one numeric pose: the same equation (:func:`pose_rate_expr`)
    evaluated on Python floats, so the controller's per-step predictions (dead reckoning, delay
    compensation) cost microseconds instead of NumPy's per-call overhead."""
    x, y, th = float(pose[0]), float(pose[1]), float(pose[2])
    v_sl, v_sr = float(u[0]), float(u[1])
    geo = icr
    b, g, dt = float(pitch), float(roll), float(dt_s)
    if not all(math.isfinite(v) for v in (th, b, g)):  # math.cos(inf) raises; NumPy gives NaN
        return np.full(3, math.nan)

    def f(theta: float) -> tuple[float, float, float]:
        return pose_rate_expr(theta, v_sl, v_sr, geo, b, g)

    if integrator is Integrator.EULER:
        dx, dy, dth = f(th)
        return np.array([x + dt * dx, y + dt * dy, th + dt * dth])
    # the rates depend on theta only, so each RK4 stage needs only the heading of the last one
    k1 = f(th)
    k2 = f(th + 0.5 * dt * k1[2])
    k3 = f(th + 0.5 * dt * k2[2])
    k4 = f(th + dt * k3[2])
    w = dt / 6.0
    return np.array(
        [
            x + w * (k1[0] + 2.0 * k2[0] + 2.0 * k3[0] + k4[0]),
            y + w * (k1[1] + 2.0 * k2[1] + 2.0 * k3[1] + k4[1]),
            th + w * (k1[2] + 2.0 * k2[2] + 2.0 * k3[2] + k4[2]),
        ]
    )


def body_to_world(theta: Any, pitch: Any, roll: Any, r_body: Any) -> tuple[Any, Any, Any]:
    """World components of a body-frame vector ``r_body = (x fwd, y left, z up)``.

    ``R = Rz(theta) Ry(pitch) Rx(roll)``, the rotation whose first two rows are Eq. 4's; used
    for the GNSS antenna lever arm: the antenna at body offset r sits at ``p + R r`` (a 1 m mast
    rolled by 6 deg moves 10 cm sideways).  Element-wise on NumPy arrays.
    """
    rx, ry, rz = (float(v) for v in r_body)
    ct, st = np.cos(theta), np.sin(theta)
    cb, sb = np.cos(pitch), np.sin(pitch)
    cg, sg = np.cos(roll), np.sin(roll)
    dx = ct * cb * rx + (ct * sb * sg - st * cg) * ry + (ct * sb * cg + st * sg) * rz
    dy = st * cb * rx + (st * sb * sg + ct * cg) * ry + (st * sb * cg - ct * sg) * rz
    dz = -sb * rx + cb * sg * ry + cb * cg * rz
    return dx, dy, dz


def wrap_angle(angle: Any) -> Any:
    """Wrap an angle (rad) to (-pi, pi]; element-wise, NumPy or CasADi."""
    if type(angle) is np.float64:  # a NumPy scalar: the float path gives the same value
        angle = float(angle)
    if type(angle) is float:  # the per-step scalar path
        if not math.isfinite(angle):
            return math.nan
        wrapped = math.fmod(angle + math.pi, 2.0 * math.pi)
        wrapped = wrapped + 2.0 * math.pi if wrapped < 0.0 else wrapped
        wrapped -= math.pi
        return math.pi if wrapped == -math.pi else wrapped
    if _is_symbolic(angle):
        return ca.atan2(ca.sin(angle), ca.cos(angle))
    a = np.asarray(angle, dtype=float)
    w = np.mod(a + np.pi, 2.0 * np.pi) - np.pi
    w = np.where(w == -np.pi, np.pi, w)
    return w if w.ndim else float(w)
