"""The slip-aware feed-forward along the horizon in two compiled calls.

A per-step fast path of :class:`~trackmpc.control.nmpc.law.NmpcLaw` for the input reference
``curvature_slip_aware``. At the M = Np + 1 horizon samples, with desired speed v_d (m/s) and
curvature kappa (1/m), the law needs

* the paper's feed-forward ``ff = clip(v_d - y_ideal * v_d kappa)`` (Eqs. 7-10, ideal geometry
  y = +-B/2), shape (M, 2);
* the estimated geometry at ``ff``: Eq. 5 at the turning ratio
  ``rho = rho_max tanh((v_l - v_r) / (rho_max sqrt((v_l + v_r)^2 + eps^2)))``, projected onto
  the physical set (:meth:`trackmpc.estimation.lm.SlipMap.icr`);
* the slip-aware input reference ``u_ref = clip(v_d - y_est * v_d kappa)`` for the first Nc
  samples (:func:`trackmpc.model.feedforward.feedforward_speeds` with that geometry);
* the body velocity ``(v_x, v_y)`` at ``ff[1:]`` with that geometry
  (:func:`trackmpc.model.kinematics.body_velocity`), whose ``atan2(v_y, |v_x|)`` is the crab angle
  (:meth:`NmpcLaw.crab_angle`).

It must give the NumPy path's numbers bit for bit, so ``tanh`` and ``arctan2`` (which NumPy
rounds differently from the C library) are evaluated by NumPy between and after the two CasADi
calls; everything else is IEEE-exact, in the NumPy path's order, without FMA contraction
(:mod:`trackmpc.fastfn`). A non-finite speed, curvature or geometry makes
:meth:`SlipHorizon.__call__` return None, and the law takes the NumPy path (C's ``fmin``/``fmax``
drop a NaN that NumPy propagates). The details: docs/controller-notes.md.
"""

from __future__ import annotations

import functools
import math

import casadi as ca
import numpy as np

from trackmpc.fastfn import FastFunction, compile_function
from trackmpc.model.kinematics import ICR, body_velocity, track_speeds_for
from trackmpc.model.slip_map import SlipMap

__all__ = ["SlipHorizon"]


def _clip(x: ca.SX, low: float, high: float) -> ca.SX:
    """``np.minimum(np.maximum(x, low), high)`` for finite x and non-zero bounds."""
    return ca.fmin(ca.fmax(x, low), high)


def _count_finite(*values: ca.SX) -> ca.SX:
    """How many entries are finite (``|x| < inf`` is false for NaN and +-inf)."""
    return ca.sum1(ca.vertcat(*[ca.fabs(v) < math.inf for v in values]))


@functools.lru_cache(maxsize=16)
def _stage_feedforward(
    m: int, track_gauge_m: float, max_speed_mps: float, rho_max: float, speed_epsilon_mps: float
) -> ca.Function:
    """``(v_d, kappa) -> (ff_l, ff_r, tanh argument, finite count)``, vectors of length m
    (the slip map enters through its ``rho_max`` and ``speed_epsilon_mps`` only)."""
    v_d, kappa = ca.SX.sym("v_d", m), ca.SX.sym("kappa", m)
    omega = v_d * kappa  # Eq. 7
    v_l, v_r = track_speeds_for(v_d, omega, ICR.ideal(track_gauge_m))  # Eqs. 8-10
    finite = _count_finite(v_l, v_r)
    ff_l, ff_r = (
        _clip(v_l, -max_speed_mps, max_speed_mps),
        _clip(v_r, -max_speed_mps, max_speed_mps),
    )
    # SlipMap.turning_ratio up to its tanh (NumPy evaluates that, see the module docstring)
    s = ff_l + ff_r
    denom = rho_max * ca.sqrt(s * s + speed_epsilon_mps**2)
    arg = (ff_l - ff_r) / denom
    fn = ca.Function("slip_horizon_ff", [v_d, kappa], [ff_l, ff_r, arg, finite])
    return compile_function(fn)


@functools.lru_cache(maxsize=16)
def _stage_geometry(m: int, nc: int, max_speed_mps: float, slip_map: SlipMap) -> ca.Function:
    """``(tanh(arg), k, ff_l, ff_r, v_d[:nc], kappa[:nc]) -> (u_l, u_r, v_x, v_y, finite)``."""
    th, k = ca.SX.sym("tanh_arg", m), ca.SX.sym("k", 6)
    ff_l, ff_r = ca.SX.sym("ff_l", m), ca.SX.sym("ff_r", m)
    v_d, kappa = ca.SX.sym("v_d", nc), ca.SX.sym("kappa", nc)
    rho = slip_map.rho_max * th  # the last line of SlipMap.turning_ratio
    raw = slip_map.raw_geometry_at_ratio(k, rho)  # Eq. 5
    finite = _count_finite(*raw)  # before the projection, whose clips would hide a NaN
    icr = slip_map.projected(*raw)
    y_l, y_r, x_c = icr.y_l, icr.y_r, icr.x_c
    head = ICR.trusted(y_l[:nc], y_r[:nc], x_c[:nc])
    u_l, u_r = track_speeds_for(v_d, v_d * kappa, head)  # feedforward_speeds with the estimate
    u_l, u_r = _clip(u_l, -max_speed_mps, max_speed_mps), _clip(u_r, -max_speed_mps, max_speed_mps)
    tail = ICR.trusted(y_l[1:], y_r[1:], x_c[1:])
    v_x, v_y, _ = body_velocity(ff_l[1:], ff_r[1:], tail)
    fn = ca.Function(
        "slip_horizon_geometry", [th, k, ff_l, ff_r, v_d, kappa], [u_l, u_r, v_x, v_y, finite]
    )
    return compile_function(fn)


class SlipHorizon:
    """The slip-aware horizon numerics of one law (module docstring); not thread-safe (one per
    controller: it owns its evaluation buffers).

    Parameters
    ----------
    slip_map : SlipMap
        The Eq. 5 map of the law (its turning-ratio regularisation and physical set).
    track_gauge_m : float
        B of the feed-forward (m).
    max_speed_mps : float
        Amplitude limit of the feed-forward (m/s), != 0.
    horizon_steps, control_steps : int
        Np and Nc: M = Np + 1 samples, Nc of them for the input reference.
    """

    def __init__(
        self,
        slip_map: SlipMap,
        track_gauge_m: float,
        max_speed_mps: float,
        horizon_steps: int,
        control_steps: int,
    ) -> None:
        if not max_speed_mps > 0.0 or not 0 < control_steps <= horizon_steps:
            raise ValueError(
                f"max_speed_mps = {max_speed_mps!r}, control_steps = {control_steps!r}, "
                f"horizon_steps = {horizon_steps!r} are not allowed: the fast path needs a "
                "speed limit > 0 (NumPy's clip at a zero or NaN bound differs from C's) and "
                "0 < Nc <= Np"
            )
        m = horizon_steps + 1
        self._m, self._nc = m, control_steps
        gauge, vmax = float(track_gauge_m), float(max_speed_mps)
        self._ff = FastFunction(
            _stage_feedforward(m, gauge, vmax, slip_map.rho_max, slip_map.speed_epsilon_mps)
        )
        self._geo = FastFunction(_stage_geometry(m, control_steps, vmax, slip_map))
        self._ff_in = [self._ff.input_buffer(i) for i in range(2)]
        self._geo_in = [self._geo.input_buffer(i) for i in range(6)]

    def __call__(
        self, speed_mps: np.ndarray, curvature_per_m: np.ndarray, k: np.ndarray, crab: bool
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray | None] | None:
        """``(ff (M, 2), u_ref (Nc, 2), crab angle (M - 1,) or None)`` for the horizon's desired
        speed and curvature (shape (M,)) and the slip parameters ``k`` (6,); None when the
        NumPy path must decide (module docstring)."""
        m, nc = self._m, self._nc
        if speed_mps.shape != (m,) or curvature_per_m.shape != (m,) or np.shape(k) != (6,):
            return None
        b_v, b_kappa = self._ff_in
        b_v[:] = speed_mps
        b_kappa[:] = curvature_per_m
        f = self._ff
        f.eval()
        if f.out(3)[0] != 2 * m:
            return None
        ff = np.empty((m, 2))
        ff[:, 0] = f.out(0)
        ff[:, 1] = f.out(1)
        b_th, b_k, b_l, b_r, b_vc, b_kc = self._geo_in
        b_th[:] = np.tanh(f.out(2))  # NumPy's tanh: the NumPy path's bits
        b_k[:] = k
        b_l[:] = ff[:, 0]
        b_r[:] = ff[:, 1]
        b_vc[:] = speed_mps[:nc]
        b_kc[:] = curvature_per_m[:nc]
        g = self._geo
        g.eval()
        if g.out(4)[0] != 3 * m:
            return None
        u_ref = np.empty((nc, 2))
        u_ref[:, 0] = g.out(0)
        u_ref[:, 1] = g.out(1)
        if not crab:
            return ff, u_ref, None
        v_x, v_y = g.out(2), g.out(3)
        ax = np.abs(v_x)
        return ff, u_ref, np.where(ax > 1e-3, np.arctan2(v_y, ax), 0.0)
