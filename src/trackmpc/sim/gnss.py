"""RTK receiver error beyond white noise: time-correlated error and RTK-float episodes under canopy.

The position a receiver reports at epoch ``t_e`` is (world frame, per axis, m)::

    p_rx    = p_antenna(t_e) + s_w n + b(t_e) + [float] f(t_e)
    b_{k+1} = e^{-dt/tau} b_k + sigma sqrt(1 - e^{-2 dt/tau}) w_k,    b_0 ~ N(0, sigma^2)

with ``s_w n`` the white noise (:class:`~trackmpc.sim.sensors.SensorConfig`
``position_sigma_m``) and ``b`` a first-order Gauss-Markov process (multipath, residual
atmosphere) advanced exactly between epochs, its vertical sigma twice the horizontal.  During an
RTK-float episode ``f`` is a second Gauss-Markov process (``float_sigma_m``, ``float_tau_s``)
started from 0 when the fix is lost; when the receiver fixes again the position steps back.

Float episodes (:class:`CanopyConfig`): inside a canopy zone (world rectangles; none means
everywhere) an episode starts with probability ``1 - exp(-rate d)`` at an epoch after the antenna
moved ``d`` metres (a Poisson process in distance travelled) and lasts an exponentially
distributed time of mean ``mean_float_s``.  Each epoch is flagged ``FixQuality.RTK_FIXED`` /
``RTK_FLOAT`` (GGA quality 4 / 5) with the 1-sigma estimate ``hypot(s_w, sigma)`` (fixed) or
``float_sigma_m`` (float).  The dual-antenna heading noise is ``sqrt(2) s_b / B_a`` for a
baseline ``B_a`` and a per-antenna noise ``s_b`` (``float_baseline_sigma_m`` in float; the UM982
data sheet's 0.1 deg at 1 m gives ``s_b = 1.2 mm``).  Each process draws from its own stream
(:data:`STREAM_CORRELATED`, :data:`STREAM_FLOAT`, spawned from the caller's seed sequence) every
epoch whatever the configuration, so switching one off leaves every other draw unchanged.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import cast

import numpy as np

from trackmpc._validate import NON_NEGATIVE, POSITIVE, InstanceOf, Validated, Vector, param
from trackmpc.interfaces import FixQuality
from trackmpc.sim.base import WorldRectangle

__all__ = [
    "STREAM_CORRELATED",
    "STREAM_FLOAT",
    "CanopyConfig",
    "CanopyZone",
    "GnssEpoch",
    "GnssErrors",
    "stream",
]

#: Spawn keys of the random streams (children of the run's seed sequence; 0 is left unused).
STREAM_CORRELATED = 1
STREAM_FLOAT = 2
#: Vertical / horizontal sigma of the correlated error.
_VERTICAL_FACTOR = 2.0


def stream(seed_seq: np.random.SeedSequence, key: int) -> np.random.Generator:
    """The generator of stream ``key`` of a seed sequence (its child with that spawn key)."""
    return np.random.default_rng(
        np.random.SeedSequence(seed_seq.entropy, spawn_key=tuple(seed_seq.spawn_key) + (int(key),))
    )


@dataclass(frozen=True, kw_only=True)
class CanopyZone(WorldRectangle):
    """A world rectangle under canopy (m): ``x_min_m <= X <= x_max_m``,
    ``y_min_m <= Y <= y_max_m``."""


def _example_zone() -> CanopyZone:
    return CanopyZone(x_min_m=0.0, x_max_m=1.0, y_min_m=0.0, y_max_m=1.0)


@dataclass(frozen=True, kw_only=True)
class CanopyConfig(Validated):
    """RTK-float episodes under canopy (module docstring); off while ``float_rate_per_m = 0``.

    Parameters
    ----------
    float_rate_per_m : float
        Episode starts per metre travelled inside a zone (1/m), >= 0.
    mean_float_s : float
        Mean episode duration (s), > 0 (exponentially distributed).
    float_sigma_m : float
        Horizontal 1-sigma of the float error per axis (m), >= 0: decimetres.
    float_tau_s : float
        Time constant of the float error (s), > 0.
    float_baseline_sigma_m : float
        Per-antenna relative position noise of the heading baseline in float (m), >= 0.
    zones : tuple of CanopyZone
        Rectangles under canopy; empty = everywhere.
    """

    float_rate_per_m: float = param(0.0, NON_NEGATIVE)
    mean_float_s: float = param(8.0, POSITIVE)
    float_sigma_m: float = param(0.15, NON_NEGATIVE)
    float_tau_s: float = param(3.0, POSITIVE)
    float_baseline_sigma_m: float = param(0.01, NON_NEGATIVE)
    zones: tuple[CanopyZone, ...] = param((), Vector(InstanceOf(CanopyZone, example=_example_zone)))

    @property
    def active(self) -> bool:
        """True when episodes can start."""
        return self.float_rate_per_m > 0.0

    def covers(self, x: float, y: float) -> bool:
        """True when (x, y) is under canopy (always, without zones)."""
        return not self.zones or any(z.contains(x, y) for z in self.zones)


@dataclass(frozen=True)
class GnssEpoch:
    """The receiver's error state at one epoch.

    Attributes
    ----------
    error_m : ndarray, shape (3,)
        Correlated (plus float) position error ``(dx, dy, dz)`` (m), white noise excluded.
    fix_quality : FixQuality
    position_sigma_m : float
        The receiver's reported 1-sigma horizontal accuracy (m).
    baseline_sigma_m : float
        Relative position noise of the heading baseline (m), or NaN without a baseline model.
    """

    error_m: np.ndarray
    fix_quality: FixQuality
    position_sigma_m: float
    baseline_sigma_m: float


def _gauss_markov(
    state: np.ndarray | None, sigma: np.ndarray, tau_s: float, dt_s: float, normal: np.ndarray
) -> np.ndarray:
    """One exact step of a first-order Gauss-Markov process (stationary start when None)."""
    if state is None or not dt_s > 0.0:
        return sigma * normal if state is None else state
    decay = math.exp(-dt_s / tau_s)
    return decay * state + sigma * math.sqrt(1.0 - decay * decay) * normal


class GnssErrors:
    """Correlated error and float episodes of one receiver, epoch by epoch (module docstring).

    Parameters
    ----------
    white_sigma_m : float
        The white position noise (for the reported sigma).
    correlated_sigma_m, correlated_tau_s : float
        Gauss-Markov sigma (m) and time constant (s) of the fixed solution's error.
    canopy : CanopyConfig
    baseline_sigma_m : float or None
        Per-antenna relative noise of the heading baseline when fixed (m); None: no model.
    seed_seq : numpy.random.SeedSequence
        Parent of the streams.
    """

    def __init__(
        self,
        *,
        white_sigma_m: float,
        correlated_sigma_m: float,
        correlated_tau_s: float,
        canopy: CanopyConfig,
        baseline_sigma_m: float | None,
        seed_seq: np.random.SeedSequence,
    ) -> None:
        self._white = float(white_sigma_m)
        self._sigma = float(correlated_sigma_m) * np.array([1.0, 1.0, _VERTICAL_FACTOR])
        self._tau = float(correlated_tau_s)
        self.canopy = canopy
        self._baseline = math.nan if baseline_sigma_m is None else float(baseline_sigma_m)
        self._float_sigma = canopy.float_sigma_m * np.array([1.0, 1.0, _VERTICAL_FACTOR])
        self._seed_seq = seed_seq
        self.correlated = float(correlated_sigma_m) > 0.0
        self.reset()

    def reset(self) -> None:
        """Back to the first epoch (fresh streams, no episode)."""
        self._rng_b = stream(self._seed_seq, STREAM_CORRELATED)
        self._rng_f = stream(self._seed_seq, STREAM_FLOAT)
        self._b: np.ndarray | None = None
        self._f: np.ndarray | None = None
        self._t = math.nan
        self._xy: tuple[float, float] | None = None
        self._float_until = -math.inf
        self._floating = False

    @property
    def active(self) -> bool:
        """True when this model changes anything (correlated error or episodes on)."""
        return self.correlated or self.canopy.active

    def epoch(self, t_s: float, x_m: float, y_m: float) -> GnssEpoch:
        """Advance to epoch ``t_s`` with the antenna at ``(x_m, y_m)``; the error there."""
        dt = t_s - self._t if math.isfinite(self._t) else math.nan
        error = np.zeros(3)
        if self.correlated:
            self._b = _gauss_markov(
                self._b, self._sigma, self._tau, dt, self._rng_b.standard_normal(3)
            )
            error = error + self._b
        if self.canopy.active:
            self._episode(t_s, x_m, y_m, dt)
            if self._floating:
                error = error + cast(np.ndarray, self._f)
        self._t, self._xy = t_s, (x_m, y_m)
        if self._floating:
            return GnssEpoch(
                error,
                FixQuality.RTK_FLOAT,
                self.canopy.float_sigma_m,
                self.canopy.float_baseline_sigma_m,
            )
        return GnssEpoch(
            error, FixQuality.RTK_FIXED, math.hypot(self._white, self._sigma[0]), self._baseline
        )

    def _episode(self, t_s: float, x_m: float, y_m: float, dt: float) -> None:
        cfg = self.canopy
        uniform = self._rng_f.random(2)
        self._f = _gauss_markov(
            self._f, self._float_sigma, cfg.float_tau_s, dt, self._rng_f.standard_normal(3)
        )  # drawn every epoch
        if self._floating and t_s >= self._float_until:
            self._floating = False
        if self._floating or self._xy is None or not cfg.covers(x_m, y_m):
            return
        moved = math.hypot(x_m - self._xy[0], y_m - self._xy[1])
        if uniform[0] < -math.expm1(-cfg.float_rate_per_m * moved):
            self._floating = True
            self._float_until = t_s - cfg.mean_float_s * math.log1p(-uniform[1])
            self._f = np.zeros(3)  # the float solution starts at the last fixed one
