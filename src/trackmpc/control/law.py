"""The interface between the safety supervisor and a tracking law.

A law (the NMPC of :mod:`trackmpc.control.nmpc.controller`, a baseline of
:mod:`trackmpc.control.baselines`,
a user's) sees a :class:`Situation` each step and returns a :class:`LawOutput`; the supervisor
(:mod:`trackmpc.control.supervisor.controller`) does everything else.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np

__all__ = ["Clock", "LawOutput", "Situation", "TrackingLaw"]

#: A monotonic clock in seconds (``time.perf_counter`` or a fake one in tests).
Clock = Callable[[], float]


@dataclass(frozen=True)
class Situation:
    """What a tracking law sees at one step.

    Attributes
    ----------
    pose : ndarray, shape (3,)
        Pose estimate ``[x, y, theta]`` (measured, or dead-reckoned when ``dead_reckoning``).
    attitude : ndarray, shape (2,)
        Last accepted ``[pitch, roll]`` (rad).
    tau_s : float
        Reference time this step tracks (s).
    last_u : ndarray, shape (2,)
        The command applied since the last step (m/s).
    slip_k : ndarray, shape (6,)
        Slip parameters k1..k6 in use (zeros without estimation).
    speed_scale : float
        The tracks' effective speed scale s in use (1: Eq. 5 alone;
        :meth:`trackmpc.model.slip_map.SlipMap.step`).
    dead_reckoning : bool
        The pose is not a full GNSS fix.
    deadline_at_s : float
        The time on the supervisor's clock by which the step must be done (s): a law that
        iterates stops by then.  (The controller's ``deadline_s`` setting is the duration.)
    shifted_plan : ndarray, shape (N, 2) or None
        The last good plan advanced to this step (held at its end), a warm start; None when
        there is none.
    cross_track_m : float
        Signed cross-track error of the measured pose against the path (m, left positive;
        :mod:`trackmpc.control.supervisor.tracking_loss`), NaN when unknown.
    rtk_fixed : bool
        The pose comes from an RTK-fixed GNSS solution of this step (not dead reckoning, not a
        float or single-point fix).
    encoder_mps : ndarray, shape (2,)
        The track speeds the encoders read at this step (m/s, left, right), NaN when unknown.
    """

    pose: np.ndarray
    attitude: np.ndarray
    tau_s: float
    last_u: np.ndarray
    slip_k: np.ndarray
    dead_reckoning: bool
    deadline_at_s: float
    shifted_plan: np.ndarray | None = None
    cross_track_m: float = math.nan
    rtk_fixed: bool = False
    speed_scale: float = 1.0
    encoder_mps: np.ndarray = field(default_factory=lambda: np.full(2, math.nan))

    @property
    def deadline_s(self) -> float:
        """The earlier name of :attr:`deadline_at_s` (warns)."""
        warnings.warn(
            "Situation.deadline_s is now Situation.deadline_at_s (a clock time, not a duration)",
            DeprecationWarning,
            stacklevel=2,
        )
        return self.deadline_at_s


@dataclass
class LawOutput:
    """What a tracking law returns.

    Attributes
    ----------
    u : ndarray, shape (2,) or None
        Track speeds to command (m/s); None when the law failed (the supervisor falls back).
    plan : ndarray, shape (N, 2) or None
        Planned inputs from this step on (the first row is ``u``), kept as the shifted-plan
        fallback of later steps.
    fallback : ndarray, shape (2,) or None
        What to command if the law failed and no plan is left (the NMPC: the feed-forward).
    faults : list of str
        Faults the law detected.
    solve_time_ms, iterations, slack, predicted_poses
        Diagnostics of the law's optimisation, if any (see :class:`~trackmpc.interfaces.Command`).
    """

    u: np.ndarray | None
    plan: np.ndarray | None = None
    fallback: np.ndarray | None = None
    faults: list[str] = field(default_factory=list)
    solve_time_ms: float = 0.0
    iterations: int = 0
    slack: float = 0.0
    predicted_poses: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))


class TrackingLaw(Protocol):
    """The tracking law of a supervised controller: a pose estimate in, track speeds out."""

    def reset(self) -> None:
        """Forget any state (warm starts)."""
        ...

    def compute(self, situation: Situation) -> LawOutput:
        """Track speeds for this step; may return ``u = None`` (failure) but should not raise."""
        ...
