"""What one supervisor carries between control steps and through one step.

:class:`SupervisorState` is the supervisor's memory from step to step (the last command, the
pose estimate and its time, the fallback and stop bookkeeping, the delay histories);
:class:`StepContext` is one step as it passes the stages (screen -> pose -> estimate -> law ->
shape -> command), with the slip estimate held once for the whole step; :func:`path_progress` is
the one place the end of the path is decided; :func:`shaped_command` the one place a step's
input becomes its command (the runtime speed limit, the amplitude and increment limits, the
report).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from enum import Enum

import numpy as np

from trackmpc.control.law import Clock, LawOutput
from trackmpc.control.supervisor.delay import CommandHistory, SpeedHistory
from trackmpc.control.supervisor.plan_memory import PlanMemory
from trackmpc.control.supervisor.screen import rate_limit
from trackmpc.estimation.lm import SlipEstimate
from trackmpc.interfaces import Command, Status
from trackmpc.model.limits import InputLimits
from trackmpc.model.slip_map import SlipMap
from trackmpc.reference import Reference

__all__ = ["PathProgress", "StepContext", "SupervisorState", "path_progress", "shaped_command"]


@dataclass
class SupervisorState:
    """Mutable state of the supervisor between steps."""

    step_index: int = 0
    last_u: np.ndarray = field(default_factory=lambda: np.zeros(2))
    plan: PlanMemory = field(default_factory=PlanMemory)  # the last good plan
    pose: np.ndarray | None = None  # last pose estimate (measured or dead-reckoned)
    attitude: np.ndarray = field(default_factory=lambda: np.zeros(2))
    time_without_fix_s: float = 0.0
    pose_t_s: float | None = None  # measurement time the pose estimate refers to (s)
    fallback_s: float = 0.0  # time on fallbacks since the last usable law output
    stop_reason: str | None = None  # why a controlled stop is in progress (None: tracking)
    finished: bool = False  # end of path reached: hold zero until reset()
    notes: list[str] = field(default_factory=list)  # faults to report with the next command
    estimate: SlipEstimate | None = None
    history: CommandHistory = field(default_factory=CommandHistory)  # commands and step times
    speeds: SpeedHistory = field(default_factory=SpeedHistory)  # encoder readings (delay.py)
    fix_age_s: float | None = None  # age of the last fix with a usable epoch time (s; delay.py)


@dataclass
class StepContext:
    """One control step as it passes the stages (screen -> pose -> estimate -> law -> shape)."""

    start_s: float  # the supervisor's clock when the step began (s)
    deadline_at_s: float  # the clock time by which the step must be done (s)
    tau_s: float  # the reference time this step tracks (s)
    faults: list[str]  # what the step reports, in the order it happened
    slip_k: np.ndarray = field(default_factory=lambda: np.zeros(6))  # k1..k6 of this step
    speed_scale: float = 1.0  # the tracks' effective speed scale s of this step
    encoder_mps: np.ndarray = field(default_factory=lambda: np.full(2, math.nan))  # read now


class PathProgress(Enum):
    TRACKING = "tracking"
    REFERENCE_ENDED = "reference_ended"  # past the reference's end time, short of its end
    FINISHED = "finished"  # at or past the last point: hold zero until reset()


def path_progress(
    state: SupervisorState,
    reference: Reference,
    pose: np.ndarray,
    tau_s: float,
    tolerance_m: float,
) -> PathProgress:
    """Where the step is on the path: finished (the reference has ended and the vehicle is
    within ``tolerance_m`` of its last point or past it; held in ``state`` until reset), the
    reference ended (still approaching the last point), or tracking."""
    if tau_s < reference.end_time_s and not state.finished:
        return PathProgress.TRACKING
    if state.finished or _at_end(reference, pose, tolerance_m):
        state.finished = True
        return PathProgress.FINISHED
    return PathProgress.REFERENCE_ENDED


def _at_end(reference: Reference, pose: np.ndarray, tolerance_m: float) -> bool:
    """Within ``tolerance_m`` of the last path point, or past it."""
    end = reference.sample(reference.end_time_s)
    dx, dy = pose[0] - float(end.x_m), pose[1] - float(end.y_m)
    th = float(end.theta_rad)
    along = math.cos(th) * dx + math.sin(th) * dy
    return math.hypot(dx, dy) <= tolerance_m or along >= 0.0


def shaped_command(
    u: np.ndarray,
    status: Status,
    ctx: StepContext,
    out: LawOutput | None,
    *,
    missed: bool,
    plan: np.ndarray,
    last_u: np.ndarray,
    limits: InputLimits,
    speed_limit_mps: float | None,
    slip_map: SlipMap,
    slip_k_std: np.ndarray,
    clock: Clock,
) -> Command:
    """The command of a step: ``u`` (m/s, shape (2,)) scaled under the runtime speed limit (one
    factor on both tracks keeps the curvature), rate-limited from ``last_u`` within ``limits``
    (Eqs. 21-22), with the step's report (the law's output ``out``, the plan ``plan``, shape
    (N, 2), the ICR of the slip estimate in use, the step time by ``clock``)."""
    u = np.asarray(u, dtype=float)
    if speed_limit_mps is not None:
        top = float(np.max(np.abs(u)))
        if top > speed_limit_mps:
            u = u * (speed_limit_mps / top)
    u = rate_limit(u, last_u, limits)
    k = ctx.slip_k
    v_sl, v_sr = float(u[0]), float(u[1])
    return Command(
        v_sl_mps=v_sl,
        v_sr_mps=v_sr,
        status=status,
        faults=tuple(ctx.faults),
        solve_time_ms=out.solve_time_ms if out is not None else 0.0,
        step_time_ms=1e3 * (clock() - ctx.start_s),
        iterations=out.iterations if out is not None else 0,
        slack=out.slack if out is not None else 0.0,
        predicted_poses=out.predicted_poses if out is not None else np.zeros((0, 3)),
        planned_inputs=plan,
        slip_k=k,
        icr=slip_map.icr(k, v_sl, v_sr).as_array(),
        reference_time_s=ctx.tau_s,
        deadline_missed=missed,
        slip_k_std=slip_k_std,
        speed_scale=ctx.speed_scale,
    )
