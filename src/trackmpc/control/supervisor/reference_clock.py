"""The supervisor's reference clock: which reference time each control step tracks.

As in the paper the reference is tracked in time: normally step k tracks the reference at
``t0 + k * Ts`` (the controller runs at a fixed rate, as on the vehicle), also while the start-up
gate waits for the first consistent fixes (the reference starts from rest, so the vehicle starts
a centimetre behind).  Three rules keep that clock meaningful when the vehicle cannot follow it:

* while a controlled stop is in progress (``STOPPING`` / ``STOPPED``) the clock follows the
  vehicle (the time of the path point closest to the pose estimate) instead of running away, so
  the vehicle resumes where it stopped when the fault clears;
* catch-up / re-sync (``resync_distance_m``, default 1 m; None = the paper's pure time
  indexing): when the tracked reference point is further than this from the pose estimate -- a
  start far off the path, a vehicle held back by a fault -- the clock is set to the time of the
  closest path point (:meth:`~trackmpc.reference.Reference.project`, searched within
  ``resync_window_m`` of the current reference point, so a path that passes close to itself, such
  as the next orchard row, is not jumped to); the law then steers onto the path from its closest
  point instead of chasing a point that is metres ahead.  In normal tracking the deviation is
  centimetres and the rule never acts;
* end of path (decided by the supervisor): once the path is finished the clock stops re-syncing.

The reference must be drivable forwards (:func:`check_drivable_forwards`).

The time is kept as ``tau_base + tau_steps * Ts`` (not accumulated step by step), so that it is
exact at every step of a long run.
"""

from __future__ import annotations

import math

import numpy as np

from trackmpc.errors import InvalidReferenceError
from trackmpc.interfaces import Status
from trackmpc.reference import Reference

__all__ = ["ReferenceClock", "check_drivable_forwards"]

_STOPPED = (Status.STOPPING, Status.STOPPED)


def check_drivable_forwards(reference: Reference, max_heading_step_rad: float) -> None:
    """Raise InvalidReferenceError when the reference's heading jumps by more than
    ``max_heading_step_rad`` between consecutive samples: a cusp, where the path reverses (the
    controllers drive forwards only)."""
    step = np.abs(np.diff(reference.theta_rad))
    if step.size and float(np.max(step)) > max_heading_step_rad:
        i = int(np.argmax(step))
        s_m = float(reference.s_m[i])
        raise InvalidReferenceError(
            f"reference is not allowed: its heading jumps by {math.degrees(step[i]):.0f} deg "
            f"at s = {s_m:.2f} m (a cusp: the path reverses there); the controller drives "
            "forwards only -- split the path at the reversal or add a turning loop"
        )


class ReferenceClock:
    """The reference time of the next control step (module docstring).

    Parameters
    ----------
    reference : Reference
        The tracked trajectory; the clock starts at its ``start_time_s``.
    period_s : float
        Control period Ts (s).
    resync_distance_m : float or None
        Distance of the reference point from the pose beyond which the clock re-syncs (m);
        None: never (the paper's pure time indexing).
    resync_window_m : float
        Half-width of the arc-length window searched for the closest path point (m).
    """

    def __init__(
        self,
        reference: Reference,
        period_s: float,
        resync_distance_m: float | None,
        resync_window_m: float,
    ) -> None:
        self._reference = reference
        self._period = period_s
        self._resync_distance_m = resync_distance_m
        self._resync_window_m = resync_window_m
        self.reset()

    def reset(self) -> None:
        """Back to the start of the reference."""
        self._base = self._reference.start_time_s
        self._steps = 0

    @property
    def time_s(self) -> float:
        """Reference time the next step tracks (s)."""
        return self._base + self._steps * self._period

    def tick(self) -> None:
        """Advance by one control period (the paper's rule)."""
        self._steps += 1

    def advance(self, status: Status, pose: np.ndarray | None, finished: bool) -> bool:
        """Set the time of the next step after a step that ended with ``status``.

        Parameters
        ----------
        status : Status
            The status of the command just issued.
        pose : ndarray, shape (3,), or None
            The pose estimate [x, y, theta] (m, m, rad); None before the first pose.
        finished : bool
            The end of the path has been reached (no re-sync any more).

        Returns
        -------
        bool
            True when the clock was re-synced to the vehicle (a ``reference_resynced`` fault).
        """
        if pose is None:  # not started yet (start-up gate): the reference runs, as in the paper
            self.tick()
            return False
        if not np.all(np.isfinite(pose)):
            if status not in _STOPPED:
                self.tick()
            return False
        if status in _STOPPED:
            self._base, self._steps = self._projected_time(pose, self.time_s), 0
            return False
        self.tick()
        if self._resync_distance_m is None or finished:
            return False
        tau = self.time_s
        ref = self._reference.sample(tau)
        if math.hypot(float(ref.x_m) - pose[0], float(ref.y_m) - pose[1]) > self._resync_distance_m:
            self._base, self._steps = self._projected_time(pose, tau), 0
            return True
        return False

    def _projected_time(self, pose: np.ndarray, tau: float) -> float:
        """Time of the path point closest to ``pose``, searched around the point at ``tau``."""
        ref = self._reference
        s_hint = float(ref.sample(tau).s_m)
        s_m = ref.project(float(pose[0]), float(pose[1]), s_hint, self._resync_window_m)[0]
        return float(ref.sample_at_s(float(s_m)).t_s)
