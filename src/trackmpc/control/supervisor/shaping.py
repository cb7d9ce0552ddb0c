"""The one mapping from a body command (speed v, yaw rate omega) to track speeds.

Every baseline tracker (:mod:`trackmpc.control.baselines`) computes a forward speed ``v`` (m/s)
and a yaw rate ``omega`` (rad/s, left positive) and turns them into track speed set-points (m/s)
here, in three steps, element-wise on scalars or arrays:

1. turning-radius limit ``|omega| <= max(|v|, v_floor) / R_min``, so no law asks for a turn
   tighter than ``R_min`` (m; at standstill, a pivot no faster than ``v_floor / R_min``). The
   default ``R_min`` (:func:`min_turn_radius_m`) is the smallest radius at which the drives'
   rated torque covers the steady-turn demand of Eqs. 2 and 23
   (:func:`trackmpc.model.limits.derive_limits`), and never below ``B/2``;
2. ICR inversion (:func:`trackmpc.model.kinematics.track_speeds_for`)
   ``v_l = v - y_l omega``, ``v_r = v - y_r omega``, with the ideal geometry ``(+B/2, -B/2, 0)``
   (Eqs. 9-10) or, given slip parameters k1..k6, the slip map's geometry (Eq. 5,
   :meth:`trackmpc.estimation.lm.SlipMap.icr`). That geometry depends on the turning ratio of the
   very track speeds being computed, so the inversion is iterated from the ideal one (three
   fixed-point passes);
3. amplitude scaling that keeps the curvature: when ``max(|v_l|, |v_r|) > v_max`` both tracks are
   scaled by ``v_max / max(|v_l|, |v_r|)``, so ``omega / v`` is kept and only the speed drops.

The increment limit (Eq. 22) is not applied here: the supervisor applies it to every
controller's command (:func:`trackmpc.model.limits.enforce`). Why the ``B/2`` floor, how fast the
inversion converges and why the scaling keeps the curvature: docs/controller-notes.md.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from trackmpc.errors import InvalidParameterError
from trackmpc.model.kinematics import ICR, track_speeds_for
from trackmpc.model.limits import DynamicsLimitParams, derive_limits
from trackmpc.model.slip_map import SlipMap
from trackmpc.model.vehicle import VehicleParams

__all__ = ["TrackShaper", "min_turn_radius_m"]

#: Passes of the slip-corrected inversion (module docstring, step 2).
_ICR_PASSES = 3


def min_turn_radius_m(
    vehicle: VehicleParams,
    speed_mps: float,
    params: DynamicsLimitParams | None = None,
    max_radius_m: float = 100.0,
) -> float:
    """The tightest steady turn the vehicle's drives can deliver (m), never below ``B/2``.

    The smallest radius ``R >= B/2`` at which the rated torque covers the larger track's torque
    demand of a steady turn at ``speed_mps`` (Eqs. 2 and 23,
    :attr:`trackmpc.model.limits.LimitDerivation.torque_feasible`), found by bisection (the demand
    falls monotonically with the radius: Nikitin's resistance coefficient does).  With the
    nominal Table 1 vehicle every radius is feasible and the result is ``B/2``; with 100 kg on
    board it is about 2.5 m.  If even ``max_radius_m`` is infeasible, ``max_radius_m``.

    Parameters
    ----------
    vehicle : VehicleParams
        The vehicle with its payload.
    speed_mps : float
        Forward speed of the turn (m/s), >= 0 (the demand grows slightly with it).
    params : DynamicsLimitParams, optional
        Coefficients of the derivation (defaults of :mod:`trackmpc.model.limits`).
    max_radius_m : float
        Upper end of the search (m).
    """
    low = 0.5 * vehicle.track_gauge_m

    def feasible(radius: float) -> bool:
        return derive_limits(vehicle, speed_mps, radius, params).torque_feasible

    if feasible(low):
        return low
    if not feasible(max_radius_m):
        return float(max_radius_m)
    high = float(max_radius_m)
    while high - low > 1e-3:
        mid = 0.5 * (low + high)
        low, high = (low, mid) if feasible(mid) else (mid, high)
    return high


@dataclass(frozen=True)
class TrackShaper:
    """Body command ``(v, omega)`` to track speeds (module docstring); element-wise.

    Parameters
    ----------
    track_gauge_m : float
        Track gauge B (m), for the ideal ICR.
    max_speed_mps : float
        Amplitude limit of a track speed (Eq. 21).
    min_turn_radius_m : float
        R_min (m), > 0.
    turn_speed_floor_mps : float
        v_floor (m/s), >= 0: the speed used in the radius limit when ``|v|`` is smaller (0
        forbids turning on the spot).
    slip_map : SlipMap, optional
        The Eq. 5 map for the slip-corrected inversion (the supervisor's); without it the
        inversion is always the ideal one.
    """

    track_gauge_m: float
    max_speed_mps: float
    min_turn_radius_m: float
    turn_speed_floor_mps: float = 0.0
    slip_map: SlipMap | None = None
    ideal_icr: ICR = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "ideal_icr", ICR.ideal(self.track_gauge_m))

    def limit_yaw_rate(self, v: Any, omega: Any) -> Any:
        """``omega`` clipped to the turning-radius limit (step 1)."""
        bound = np.maximum(np.abs(v), self.turn_speed_floor_mps) / self.min_turn_radius_m
        return np.clip(omega, -bound, bound)

    def invert(self, v: Any, omega: Any, slip_k: np.ndarray | None = None) -> tuple[Any, Any]:
        """Track speeds ``(v_l, v_r)`` that give body speed ``v`` and yaw rate ``omega`` (step 2),
        before any limit."""
        v_l, v_r = track_speeds_for(v, omega, self.ideal_icr)
        if slip_k is None or self.slip_map is None or not np.any(slip_k):
            return v_l, v_r
        for _ in range(_ICR_PASSES):
            v_l, v_r = track_speeds_for(v, omega, self.slip_map.icr(slip_k, v_l, v_r))
        return v_l, v_r

    def scale(self, v_l: Any, v_r: Any) -> tuple[Any, Any]:
        """Both tracks scaled down together to the amplitude limit (step 3)."""
        v_max = self.max_speed_mps
        factor = v_max / np.maximum(np.maximum(np.abs(v_l), np.abs(v_r)), v_max)
        return v_l * factor, v_r * factor

    def shape(self, v: Any, omega: Any, slip_k: np.ndarray | None = None) -> tuple[Any, Any]:
        """Steps 1-3 on finite inputs: ``(v_l, v_r)`` as separate arrays (m/s)."""
        return self.scale(*self.invert(v, self.limit_yaw_rate(v, omega), slip_k))

    def track_speeds(self, v: Any, omega: Any, slip_k: np.ndarray | None = None) -> np.ndarray:
        """Steps 1-3: track speeds ``[..., (v_l, v_r)]`` for body commands ``v, omega``.

        Parameters
        ----------
        v, omega : float or ndarray
            Forward speed (m/s) and yaw rate (rad/s, left positive), broadcast together.
        slip_k : ndarray, shape (6,), optional
            Slip parameters k1..k6 (zeros or None: the ideal inversion).

        Returns
        -------
        ndarray, shape (..., 2)
            Left and right track speeds (m/s) inside the amplitude limit; non-finite inputs
            give 0 (a law that produced NaN commands nothing rather than garbage).
        """
        v = np.asarray(v, dtype=float)
        omega = np.asarray(omega, dtype=float)
        ok = np.isfinite(v) & np.isfinite(omega)
        v, omega = np.where(ok, v, 0.0), np.where(ok, omega, 0.0)
        with np.errstate(over="ignore", invalid="ignore"):
            out = np.stack(np.broadcast_arrays(*self.shape(v, omega, slip_k)), axis=-1)
        return np.where(np.isfinite(out), out, 0.0)

    @classmethod
    def for_vehicle(
        cls,
        vehicle: VehicleParams,
        max_speed_mps: float,
        min_turn_radius: float | None,
        turn_speed_floor_mps: float,
        slip_map: SlipMap | None = None,
    ) -> TrackShaper:
        """A shaper for ``vehicle``; ``min_turn_radius=None`` derives R_min from it
        (:func:`min_turn_radius_m` at the amplitude limit's speed)."""
        radius = (
            min_turn_radius
            if min_turn_radius is not None
            else min_turn_radius_m(vehicle, max_speed_mps)
        )
        if not (math.isfinite(radius) and radius > 0):
            raise InvalidParameterError(
                f"TrackShaper.min_turn_radius_m = {radius!r} is not "
                "allowed: it must be a finite number > 0"
            )
        return cls(
            track_gauge_m=vehicle.track_gauge_m,
            max_speed_mps=max_speed_mps,
            min_turn_radius_m=float(radius),
            turn_speed_floor_mps=turn_speed_floor_mps,
            slip_map=slip_map,
        )
