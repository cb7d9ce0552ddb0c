"""The result of :func:`~trackmpc.control.check.check_controller`: what a controller did wrong.

:class:`ViolationKind` names the rule a controller broke, :class:`Violation` is one broken rule
in one step of one case, :class:`CheckReport` the outcome of a whole check (the cases run, the
steps, every violation).  Part of :mod:`trackmpc.control.check`, which re-exports them.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from enum import Enum

__all__ = ["CheckReport", "Violation", "ViolationKind"]


class ViolationKind(str, Enum):
    """What a controller did wrong."""

    RAISED = "raised"  # step() raised
    NOT_A_COMMAND = "not_a_command"  # step() returned something else
    LIMITS = "limits"  # non-finite, above the amplitude limit or more than one increment
    NONDETERMINISTIC = "nondeterministic"  # reset() + the same measurements, other commands
    RESET_RAISED = "reset_raised"  # reset() raised
    NAME = "name"  # name is not a non-empty str


@dataclass(frozen=True)
class Violation:
    """One broken rule.

    Attributes
    ----------
    case : str
        The case it happened in (the module docstring of :mod:`trackmpc.control.check`).
    step : int
        Step within the case (-1: the case as a whole).
    kind : ViolationKind
    detail : str
    """

    case: str
    step: int
    kind: ViolationKind
    detail: str

    def __str__(self) -> str:
        where = f"step {self.step}" if self.step >= 0 else "case"
        return f"[{self.case}, {where}] {self.kind.value}: {self.detail}"


@dataclass(frozen=True)
class CheckReport:
    """Result of :func:`~trackmpc.control.check.check_controller`.

    Attributes
    ----------
    name : str
        The controller's name (``repr`` of it if it has none).
    cases : tuple of str
        The cases run, in order.
    steps : int
        Controller steps run in total.
    violations : tuple of Violation
        Every violation found (empty: the controller passed).
    """

    name: str
    cases: tuple[str, ...]
    steps: int
    violations: tuple[Violation, ...] = field(default_factory=tuple)

    @property
    def passed(self) -> bool:
        """No violation."""
        return not self.violations

    def summary(self) -> str:
        """One line, then one line per violation."""
        head = (
            f"controller {self.name!r}: {len(self.violations)} violation(s) in "
            f"{len(self.cases)} cases, {self.steps} steps"
        )
        return "\n".join([head, *(f"  {v}" for v in self.violations)])
