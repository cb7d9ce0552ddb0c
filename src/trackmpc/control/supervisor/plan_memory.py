"""The last good plan of the tracking law, for the supervisor's first fallback.

When the law fails or overruns its deadline, the supervisor applies the input the last good plan
scheduled for this step: the plan made at step j, shape (N, 2), is advanced by the steps since
(row ``k - j`` at step k) and held at its last row; once it is N steps old it is gone, and the
supervisor falls back to the law's feed-forward or stops.
"""

from __future__ import annotations

import numpy as np

__all__ = ["PlanMemory"]


class PlanMemory:
    """The last good plan and the step it was made at (module docstring)."""

    def __init__(self) -> None:
        self.clear()

    def clear(self) -> None:
        """Forget the plan (a stop, an emergency, a reset)."""
        self._plan: np.ndarray | None = None
        self._step = -1

    def store(self, plan: np.ndarray, step_index: int) -> None:
        """Keep ``plan`` ([v_sl, v_sr] per step, m/s, shape (N, 2)) made at ``step_index``."""
        self._plan, self._step = plan, step_index

    def shifted(self, step_index: int) -> np.ndarray | None:
        """The plan advanced to ``step_index`` (held at its end), shape (N, 2); None when there
        is none or it is N steps old."""
        if self._plan is None:
            return None
        age = step_index - self._step
        n = self._plan.shape[0]
        if age >= n:
            return None
        idx = np.minimum(np.arange(age, age + n), n - 1)
        return self._plan[idx]
