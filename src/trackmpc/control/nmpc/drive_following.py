"""Whether the drives follow their commands: the NMPC law's drive-saturation flag.

A drive at its torque or power limit (a hard soil patch in a headland turn, a heavy payload
on a slope) delivers less than it is commanded, and a law whose model assumes the commanded
speeds keeps asking for more: behind its reference in a turn, it tightens the turn, and a
tighter skid-steer turn needs more torque still.  :class:`DriveFollowing` keeps, per track,
the gap ``|u| - |v|`` between the command applied since the last step ``u`` and the encoder
speed ``v`` read at this step (the drive's effect of that command) and averages it over the
last ``window_steps`` control steps; the drives *cannot follow* while the mean gap of either
track exceeds ``gap_mps``.  A drive running faster than commanded (downhill, back-driven)
counts as following.  Steps without a finite encoder reading leave the flag as it was.
"""

from __future__ import annotations

import math
from collections import deque

import numpy as np

__all__ = ["DriveFollowing"]


class DriveFollowing:
    """The mean command-to-encoder gap per track over the last steps (module docstring).

    Parameters
    ----------
    gap_mps : float
        Mean gap (m/s) above which a track counts as not following, > 0.
    window_steps : int
        Number of control steps averaged, >= 1; the flag is raised only once the window is
        full.
    """

    def __init__(self, gap_mps: float, window_steps: int) -> None:
        self._gap_mps = float(gap_mps)
        self._left: deque[float] = deque(maxlen=int(window_steps))
        self._right: deque[float] = deque(maxlen=int(window_steps))
        self._saturated = False

    @property
    def saturated(self) -> bool:
        """Whether a drive could not follow its command over the last window."""
        return self._saturated

    def reset(self) -> None:
        """Forget the window."""
        self._left.clear()
        self._right.clear()
        self._saturated = False

    def update(self, command: np.ndarray, encoder_mps: np.ndarray) -> bool:
        """Add one step: the command applied since the last step and the encoder speeds read
        now, shape (2,) each (m/s).  Returns :attr:`saturated`."""
        # plain floats: this runs every control step, and five-element means need no NumPy
        u_l, u_r = float(command[0]), float(command[1])
        v_l, v_r = float(encoder_mps[0]), float(encoder_mps[1])
        if not all(math.isfinite(x) for x in (u_l, u_r, v_l, v_r)):
            return self._saturated
        self._left.append(abs(u_l) - abs(v_l))
        self._right.append(abs(u_r) - abs(v_r))
        n = len(self._left)
        if n < (self._left.maxlen or 1):
            self._saturated = False
        else:
            gap = self._gap_mps
            self._saturated = sum(self._left) / n > gap or sum(self._right) / n > gap
        return self._saturated
