"""The last good plan of the tracking law, for the supervisor's first fallback.

When the law fails or overruns its deadline, the supervisor applies the input the last good plan
scheduled for this step: the plan made at step j, shape (N, 2), is advanced by the steps since
(row ``k - j`` at step k) and held at its last row; once it is N steps old it is gone, and the
supervisor falls back to the law's feed-forward or stops.
"""

from __future__ import annotations

import numpy as np

from trackmpc.control.supervisor.screen import stop_command
from trackmpc.interfaces import Status
from trackmpc.model.limits import InputLimits

__all__ = ["PlanMemory", "fallback_input"]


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


def fallback_input(
    shifted_plan: np.ndarray | None,
    feedforward: np.ndarray | None,
    missed: bool,
    last_u: np.ndarray,
    limits: InputLimits,
) -> tuple[np.ndarray, Status]:
    """The input of a step whose law failed or overran (``missed``), in the order of the module
    docstring: the shifted plan's first row, else a finite feed-forward, else one step of a
    controlled stop from ``last_u``; with the status that says which (m/s, shape (2,))."""
    if shifted_plan is not None:
        return shifted_plan[0], (Status.SOLVER_SLOW_PLAN if missed else Status.SOLVER_FAILED_PLAN)
    if feedforward is not None and np.all(np.isfinite(feedforward)):
        return np.asarray(feedforward, dtype=float), Status.SOLVER_FAILED_FEEDFORWARD
    return stop_command(last_u, limits), Status.STOPPING
