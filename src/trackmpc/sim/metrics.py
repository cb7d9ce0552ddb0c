"""Tracking metrics of a run, in the paper's units (Tables 3-6: cm and rad).

At each control step k the pose at t_k is compared with the reference at the *same simulated
time* (the log's ``ref_*`` columns, ``ref_t_s = start + t_k``: the paper's metric), not at the
reference time the controller tracked internally (``ctrl_ref_t_s``), twice: **true**
(``tracking_cm``, ``lateral_cm``, ``longitudinal_cm``, ``heading_rad``), from the simulator's
truth (``true_*`` columns, the vehicle centre; Table 3's kind), and **measured**
(``measured_tracking_cm``, ...), from what the vehicle's GNSS/INS reported (``meas_*`` columns,
receiver errors and latency included; steps without a fix left out; Tables 4-6's kind).

* tracking deviation (Table 3): the cross-track distance to the reference *path*, ``|d_perp|``;
* lateral / longitudinal deviation (Tables 4-6): ``|e_y|`` / ``|e_x|`` of the position error at
  the same time in the reference's frame, ``e = R(theta_ref)^T (p - p_ref)``;
* heading deviation: ``|wrap(theta - theta_ref)|``;
* global components (``global_x_cm``, ``global_y_cm``): ``R(alpha) (p - p_ref)`` in the frame
  {XOY} the GNSS reports in (east, north), ``alpha`` the scenario's x axis counter-clockwise from
  east (``site_azimuth_deg``; absent: the scenario's frame), our reading of the paper's
  ``E = S_r - S = [E_x, E_y, E_theta]`` (Sec. 2.3).

Each is summarised by mean, standard deviation, maximum and RMS of the absolute values over the
whole run, the start transient (until the reference's start ramp reaches cruise speed,
:func:`start_transient_s`, plus ``START_SETTLE_S`` = 2 s) and the steady state after it, and --
to show *where* a difference between controllers comes from -- over the steps in a turn (the
reference's curvature at the same time ``|kappa| >= TURN_CURVATURE_PER_M``), on the straights
(the other steps) and with an RTK-float fix (the measured fix quality of the step).
Controller statistics: solve time mean/std/p99/max (ms), deadline misses, slack activations,
constraint violations (must be 0: :func:`trackmpc.model.limits.command_violations`), command
smoothness (mean |du| per step, m/s) and the share of RTK-fixed steps (``rtk_fixed_fraction``).
"""

from __future__ import annotations

import logging
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from trackmpc.interfaces import FixQuality
from trackmpc.io.runlog import RunLog
from trackmpc.model.kinematics import wrap_angle
from trackmpc.model.limits import InputLimits, command_violations
from trackmpc.reference import Reference

__all__ = [
    "NAN_STATS",
    "Deviations",
    "PhaseStats",
    "RunMetrics",
    "Stats",
    "TURN_CURVATURE_PER_M",
    "compute_metrics",
    "deviations",
    "global_components",
    "position_error",
    "site_azimuth_rad",
    "start_transient_s",
]

_LOG = logging.getLogger(__name__)

#: A slack above this counts as an activation (m/s).
SLACK_TOL = 1e-9
#: Settling time added to the reference's start ramp for the start transient (s).
START_SETTLE_S = 2.0
#: A step is in a turn where the reference's curvature is at least this (1/m): radii up to 5 m,
#: every headland turn, corner and slalom arc of the built-in paths; the gentle s-curve of the
#: field rows (radii of tens of metres) counts as straight.
TURN_CURVATURE_PER_M = 0.2


@dataclass(frozen=True)
class Deviations:
    """Per-step signed deviations (m, rad), each shape (n,)."""

    tracking_m: np.ndarray  # signed cross-track distance to the path, + = left of the path
    lateral_m: np.ndarray  # e_y in the reference frame at the same time
    longitudinal_m: np.ndarray  # e_x in the reference frame (+ = ahead of the reference)
    heading_rad: np.ndarray  # wrap(theta - theta_ref)
    global_x_m: np.ndarray  # E_x of p - p_ref in the global frame {XOY} (east)
    global_y_m: np.ndarray  # E_y of p - p_ref in the global frame {XOY} (north)


def site_azimuth_rad(log: RunLog) -> float:
    """The direction of the log's x axis in the global frame (rad; its metadata's
    ``site_azimuth_deg``, 0 when absent: the log's frame is the global one).  NaN when the
    metadata holds something that is not a finite number."""
    value = log.metadata.get("site_azimuth_deg", 0.0)
    if isinstance(value, bool) or not isinstance(value, int | float) or not np.isfinite(value):
        _LOG.warning(
            "run metadata site_azimuth_deg = %r is not a finite number: the global_* metrics "
            "of this run are NaN",
            value,
        )
        return float("nan")
    return float(np.radians(value))


def position_error(log: RunLog, measured: bool = False) -> tuple[np.ndarray, np.ndarray]:
    """``p - p_ref`` of every logged step in the log's frame (m): true, or ``measured``."""
    prefix = "meas_" if measured else "true_"
    return log[f"{prefix}x_m"] - log["ref_x_m"], log[f"{prefix}y_m"] - log["ref_y_m"]


def global_components(
    dx: np.ndarray, dy: np.ndarray, azimuth_rad: float
) -> tuple[np.ndarray, np.ndarray]:
    """``(E_x, E_y) = R(azimuth) (dx, dy)``: a position error in the log's frame as components in
    the global frame, the log's x axis pointing ``azimuth_rad`` counter-clockwise from the
    global x axis (east) (m)."""
    ca, sa = np.cos(azimuth_rad), np.sin(azimuth_rad)
    return ca * dx - sa * dy, sa * dx + ca * dy


def deviations(
    log: RunLog, reference: Reference, measured: bool = False, azimuth_rad: float = 0.0
) -> Deviations:
    """Deviations of every logged step (see the module docstring): true, or ``measured`` from
    the ``meas_*`` columns (NaN where the measurement is); ``azimuth_rad`` is the direction of
    the log's x axis in the global frame (:func:`site_azimuth_rad`)."""
    prefix = "meas_" if measured else "true_"
    x, y = log[f"{prefix}x_m"], log[f"{prefix}y_m"]
    dx, dy = position_error(log, measured)
    th = log["ref_theta_rad"]
    c, s = np.cos(th), np.sin(th)
    cross = np.full(len(x), np.nan)
    finite = np.isfinite(x) & np.isfinite(y)
    if finite.any():  # global search: robust when far off the path
        cross[finite] = reference.project(x[finite], y[finite])[1]
    global_x, global_y = global_components(dx, dy, azimuth_rad)
    return Deviations(
        tracking_m=cross,
        lateral_m=-s * dx + c * dy,
        longitudinal_m=c * dx + s * dy,
        heading_rad=np.asarray(wrap_angle(log[f"{prefix}theta_rad"] - th)),
        global_x_m=global_x,
        global_y_m=global_y,
    )


@dataclass(frozen=True)
class Stats:
    """Mean, standard deviation, maximum and RMS of absolute values."""

    mean: float
    std: float
    max: float
    rms: float

    @classmethod
    def of(cls, values: np.ndarray, scale: float = 1.0) -> Stats:
        a = np.abs(np.asarray(values, dtype=float)) * scale
        a = a[np.isfinite(a)]
        if a.size == 0:
            return cls(np.nan, np.nan, np.nan, np.nan)
        return cls(float(a.mean()), float(a.std()), float(a.max()), float(np.sqrt(np.mean(a**2))))


#: The statistics of nothing (a deviation that could not be computed).
NAN_STATS = Stats(np.nan, np.nan, np.nan, np.nan)


@dataclass(frozen=True)
class PhaseStats:
    """The deviation statistics of one part of a run (cm and rad, as :class:`RunMetrics`)."""

    tracking_cm: Stats
    lateral_cm: Stats
    longitudinal_cm: Stats
    heading_rad: Stats

    @classmethod
    def of(cls, dev: Deviations, keep: np.ndarray) -> PhaseStats:
        return cls(
            tracking_cm=Stats.of(dev.tracking_m[keep], 100.0),
            lateral_cm=Stats.of(dev.lateral_m[keep], 100.0),
            longitudinal_cm=Stats.of(dev.longitudinal_m[keep], 100.0),
            heading_rad=Stats.of(dev.heading_rad[keep]),
        )


def start_transient_s(reference: Reference, settle_s: float = START_SETTLE_S) -> float:
    """Duration of the start transient (s after the reference's start): the end of its start
    ramp (the first sample whose speed is not exceeded by the next one) plus ``settle_s``."""
    v = reference.speed_mps
    rising = np.flatnonzero(np.diff(v) <= 0.0)
    ramp_end = int(rising[0]) if rising.size else len(v) - 1
    return float(reference.t_s[ramp_end] - reference.start_time_s) + settle_s


@dataclass(frozen=True)
class RunMetrics:
    """All indicators of one run (see the module docstring).

    ``tracking_cm`` .. ``heading_rad`` are the true deviations (Table 3's kind);
    ``measured_*`` the deviations the vehicle's GNSS/INS measured (Tables 4-6's kind);
    ``global_x_cm`` / ``global_y_cm`` (and their ``measured_`` kind) the components of the
    position error in the global frame, our reading of the paper's E_x / E_y (module docstring);
    ``start_transient`` / ``steady_state``, ``turns`` / ``straights`` and ``rtk_float`` the
    true deviations over those steps (NaN statistics where a run has none).
    """

    tracking_cm: Stats
    lateral_cm: Stats
    longitudinal_cm: Stats
    heading_rad: Stats
    solve_ms: dict[str, float]
    step_ms: dict[str, float]
    deadline_misses: int
    slack_activations: int
    constraint_violations: int
    smoothness_mps: float
    steps: int
    end_reason: str
    measured_tracking_cm: Stats
    measured_lateral_cm: Stats
    measured_longitudinal_cm: Stats
    measured_heading_rad: Stats
    rtk_fixed_fraction: float
    start_transient_s: float = 0.0
    start_transient: PhaseStats | None = None
    steady_state: PhaseStats | None = None
    global_x_cm: Stats = NAN_STATS
    global_y_cm: Stats = NAN_STATS
    measured_global_x_cm: Stats = NAN_STATS
    measured_global_y_cm: Stats = NAN_STATS
    turns: PhaseStats | None = None
    straights: PhaseStats | None = None
    rtk_float: PhaseStats | None = None

    def to_dict(self) -> dict[str, Any]:
        """Plain-Python dict (JSON-ready)."""
        return asdict(self)


def _timing(values: np.ndarray) -> dict[str, float]:
    v = np.asarray(values, dtype=float)
    if v.size == 0:
        return {"mean": np.nan, "std": np.nan, "p99": np.nan, "max": np.nan}
    return {
        "mean": float(v.mean()),
        "std": float(v.std()),
        "p99": float(np.percentile(v, 99)),
        "max": float(v.max()),
        "median": float(np.median(v)),
    }


def log_limits(log: RunLog) -> InputLimits:
    """The limits a run was made with (its metadata; Table 2 if absent)."""
    meta = log.metadata
    return InputLimits(
        max_speed_mps=float(meta.get("max_speed_mps", 0.6)),
        max_increment_mps=float(meta.get("max_increment_mps", 0.1)),
    )


def _violations(log: RunLog) -> tuple[int, float]:
    u = np.stack([log["cmd_v_sl_mps"], log["cmd_v_sr_mps"]], axis=1)
    du = np.diff(np.vstack([np.zeros((1, 2)), u]), axis=0)
    return int(np.sum(command_violations(u, log_limits(log)))), float(np.mean(np.abs(du)))


def compute_metrics(
    log: RunLog, reference: Reference, skip_s: float = 0.0, transient_s: float | None = None
) -> RunMetrics:
    """Indicators of a run; ``skip_s`` leaves out the start (s) for the deviation statistics;
    ``transient_s`` is the start transient's duration (default :func:`start_transient_s`)."""
    azimuth = site_azimuth_rad(log)
    dev = deviations(log, reference, azimuth_rad=azimuth)
    meas = deviations(log, reference, measured=True, azimuth_rad=azimuth)
    t = log["t_s"]
    keep = t >= skip_s
    whole = PhaseStats.of(dev, keep)
    transient = start_transient_s(reference) if transient_s is None else float(transient_s)
    start = keep & (t - float(t[0]) < transient) if len(t) else keep
    violations, smooth = _violations(log)
    quality = np.asarray(log["meas_fix_quality"])
    fixed = quality[keep] == FixQuality.RTK_FIXED.value
    turning = np.abs(np.asarray(log["ref_curvature_per_m"], dtype=float)) >= TURN_CURVATURE_PER_M
    return RunMetrics(
        tracking_cm=whole.tracking_cm,
        lateral_cm=whole.lateral_cm,
        longitudinal_cm=whole.longitudinal_cm,
        heading_rad=whole.heading_rad,
        solve_ms=_timing(log["solve_ms"]),
        step_ms=_timing(log["step_ms"]),
        deadline_misses=int(np.sum(log["deadline_missed"])),
        slack_activations=int(np.sum(log["slack"] > SLACK_TOL)),
        constraint_violations=violations,
        smoothness_mps=smooth,
        steps=len(log),
        end_reason=log.end_reason,
        measured_tracking_cm=Stats.of(meas.tracking_m[keep], 100.0),
        measured_lateral_cm=Stats.of(meas.lateral_m[keep], 100.0),
        measured_longitudinal_cm=Stats.of(meas.longitudinal_m[keep], 100.0),
        measured_heading_rad=Stats.of(meas.heading_rad[keep]),
        rtk_fixed_fraction=float(np.mean(fixed)) if fixed.size else float("nan"),
        start_transient_s=transient,
        start_transient=PhaseStats.of(dev, start),
        steady_state=PhaseStats.of(dev, keep & ~start),
        global_x_cm=Stats.of(dev.global_x_m[keep], 100.0),
        global_y_cm=Stats.of(dev.global_y_m[keep], 100.0),
        measured_global_x_cm=Stats.of(meas.global_x_m[keep], 100.0),
        measured_global_y_cm=Stats.of(meas.global_y_m[keep], 100.0),
        turns=PhaseStats.of(dev, keep & turning),
        straights=PhaseStats.of(dev, keep & ~turning),
        rtk_float=PhaseStats.of(dev, keep & (quality == FixQuality.RTK_FLOAT.value)),
    )
