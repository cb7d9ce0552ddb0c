"""Settings of the NMPC problem (Table 2 of the paper): :class:`OcpConfig` and its solver options.

The problem itself is stated in :mod:`trackmpc.control.nmpc.ocp`.
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import Enum

from trackmpc._validate import (
    NON_NEGATIVE,
    POSITIVE,
    POSITIVE_INT,
    Choice,
    InstanceOf,
    Maybe,
    Validated,
    Vector,
    param,
)
from trackmpc.fastfn import JitMode
from trackmpc.model.kinematics import Integrator
from trackmpc.model.limits import InputLimits

__all__ = ["ErrorFrame", "OcpConfig", "QpSolver", "SolverKind"]


class ErrorFrame(str, Enum):
    """The frame of the position error that ``q_weights[0:2]`` weigh."""

    WORLD = "world"  # x, y (Eq. 11 as the paper writes it)
    PATH = "path"  # along and across the reference heading (lag and contour error)


class SolverKind(str, Enum):
    """How the OCP is solved."""

    GAUSS_NEWTON = "gauss_newton"  # Gauss-Newton SQP + DAQP, converged (real-time default)
    RTI = "rti"  # one Gauss-Newton SQP iteration per control step
    SQP = "sqp"  # CasADi sqpmethod, exact Hessian
    IPOPT = "ipopt"  # reference interior-point solver


class QpSolver(str, Enum):
    """QP solvers shipped with the CasADi wheel that suit this dense 7-variable QP."""

    DAQP = "daqp"
    QRQP = "qrqp"
    OSQP = "osqp"
    QPOASES = "qpoases"


@dataclass(frozen=True, kw_only=True)
class OcpConfig(Validated):
    """Settings of the NMPC problem; defaults are the paper's Table 2 unless noted.

    Parameters
    ----------
    horizon_steps : int
        Np = 12 (Table 2).
    control_steps : int
        Nc = 3 (Table 2); inputs are held after Nc.
    period_s : float
        Ts = 0.1 s (Table 2).
    q_weights : tuple of float
        diag(Q): weights of the x, y and heading errors, each >= 0; (50, 50, 10) (Table 2).
        With ``error_frame = path`` the first two weigh the errors along and across the
        reference heading instead.
    error_frame : ErrorFrame
        Beyond the paper: ``world`` (the paper's x, y) or ``path`` (the position error rotated
        into the reference heading of each predicted step, so that lag and contour error are
        weighted apart; equal weights give the same cost either way).
    q_weights_rtk_fixed : tuple of float or None
        Beyond the paper: diag(Q) for the steps whose fix is RTK fixed, ``q_weights`` for the
        others (weights scheduled on what the receiver says of its position); None =
        ``q_weights`` at every step.
    lag_weight_far : float or None
        Beyond the paper, with ``error_frame = path``: the lag weight once the vehicle is
        ``2 lag_far_m`` or more along the path from its reference point (ramped linearly from
        the scheduled lag weight at ``lag_far_m``); None = the lag weight alone.  A light lag
        weight suits centimetre errors; a vehicle held back by its drives must not give up
        progress for heading.
    lag_weight_saturated : float or None
        Beyond the paper: ``lag_weight_far`` while a drive cannot follow its command (the law's
        drive-saturation flag, :mod:`trackmpc.control.nmpc.drive_following`): held back by
        its drives in a turn, a vehicle whose contour and heading weights outweigh the lag
        tightens the turn, which needs more torque still; None = ``lag_weight_far``.
    lag_far_m : float
        Where the ramp to ``lag_weight_far`` starts (m), > 0.
    r_weights : tuple of float
        diag(R): weights of the track speeds against their reference, each >= 0; (2, 2)
        (Table 2).
    s_weights : tuple of float
        diag(S): weights of the track speed increments, each >= 0; (5, 5) (Table 2).
    limits : InputLimits
        Eq. 21-22 bounds, Table 2 (0.6 m/s, 0.1 m/s per period).
    slack_weight : float
        rho of Eq. 11 (quadratic slack penalty).
    slack_linear_weight : float
        rho_1, the exact-penalty term (beyond the paper, see the module docstring).
    integrator : Integrator
        Prediction discretisation; forward Euler is Eq. 13.
    solver : SolverKind
        How the OCP is solved.
    qp_solver : QpSolver
        QP solver of the Gauss-Newton SQP / RTI and of ``sqp``.
    max_iterations : int
        Iteration cap of the SQP methods (IPOPT: 200).
    step_tolerance : float
        Gauss-Newton stops when the largest change of an input is below this (m/s).
    jit : JitMode
    """

    horizon_steps: int = param(12, POSITIVE_INT)  # Table 2: Np
    control_steps: int = param(3, POSITIVE_INT)  # Table 2: Nc
    period_s: float = param(0.1, POSITIVE)  # Table 2: Ts
    q_weights: tuple[float, float, float] = param((50.0, 50.0, 10.0), Vector(NON_NEGATIVE, 3))
    error_frame: ErrorFrame = param(ErrorFrame.WORLD, Choice(ErrorFrame))
    q_weights_rtk_fixed: tuple[float, float, float] | None = param(
        None, Maybe(Vector(NON_NEGATIVE, 3), "q_weights at every step")
    )
    lag_weight_far: float | None = param(None, Maybe(NON_NEGATIVE, "the lag weight alone"))
    lag_weight_saturated: float | None = param(
        None, Maybe(NON_NEGATIVE, "lag_weight_far with the drives saturated")
    )
    lag_far_m: float = param(0.1, POSITIVE)
    r_weights: tuple[float, float] = param((2.0, 2.0), Vector(NON_NEGATIVE, 2))  # Table 2
    s_weights: tuple[float, float] = param((5.0, 5.0), Vector(NON_NEGATIVE, 2))  # Table 2
    limits: InputLimits = param(constraint=InstanceOf(InputLimits), factory=InputLimits)
    slack_weight: float = param(1e3, POSITIVE)
    slack_linear_weight: float = param(1e5, POSITIVE)
    integrator: Integrator = param(Integrator.EULER, Choice(Integrator))  # Eq. 13
    solver: SolverKind = param(SolverKind.GAUSS_NEWTON, Choice(SolverKind))
    qp_solver: QpSolver = param(QpSolver.DAQP, Choice(QpSolver))
    max_iterations: int = param(30, POSITIVE_INT)
    step_tolerance: float = param(1e-9, POSITIVE)
    jit: JitMode = param(JitMode.AUTO, Choice(JitMode))

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.control_steps > self.horizon_steps:
            self._reject("control_steps", f"<= horizon_steps = {self.horizon_steps}")
        if self.lag_weight_far is not None and self.error_frame is not ErrorFrame.PATH:
            self._reject("lag_weight_far", "None unless error_frame is 'path'")
        if self.lag_weight_saturated is not None and self.lag_weight_far is None:
            self._reject("lag_weight_saturated", "None unless lag_weight_far is set")

    @property
    def n_decision(self) -> int:
        """Number of decision variables: 2 Nc inputs + the slack."""
        return 2 * self.control_steps + 1
