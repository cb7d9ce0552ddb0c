"""Long runs: one controller for minutes of simulated time against a cheap synthetic plant, with
a fault every 20 s, to find leaks, drift and growing windows (:func:`long_run`).
"""

from __future__ import annotations

import math
from collections import Counter
from dataclasses import dataclass
from typing import Any

import numpy as np

from trackmpc.analysis.reliability.inject import MEASUREMENT_FIELDS
from trackmpc.control.nmpc.controller import TrackingController
from trackmpc.interfaces import Measurement
from trackmpc.model.limits import command_violations

__all__ = ["LongRunResult", "long_run"]


@dataclass(frozen=True)
class LongRunResult:
    """Outcome of :func:`long_run`.

    Attributes
    ----------
    steps : int
        Control steps run.
    simulated_s, wall_s : float
        Simulated and wall-clock time (s).
    deadline_misses : int
        Steps whose command was late (``Command.deadline_missed``).
    step_ms : dict
        Step time statistics (mean, median, p99, max) in ms.
    memory_growth_bytes : int
        Growth of the Python heap traced by ``tracemalloc`` from the end of the warm-up to the
        end of the run (bytes); -1 when not traced.
    rss_growth_bytes : int
        Growth of the resident set size over the same span (bytes; Linux ``/proc``, else -1).
    max_window_length : int
        Largest estimator window seen (must not exceed ``LMConfig.window_samples``).
    max_abs_k : float
        Largest |k_i| in use over the run (m).
    violations : int
        Commands that were non-finite or outside the amplitude or increment limits.
    status_counts : dict
        Steps per status.
    max_cte_m : float
        Largest cross-track error of the synthetic vehicle outside fault windows (m).
    """

    steps: int
    simulated_s: float
    wall_s: float
    deadline_misses: int
    step_ms: dict[str, float]
    memory_growth_bytes: int
    rss_growth_bytes: int
    max_window_length: int
    max_abs_k: float
    violations: int
    status_counts: dict[str, int]
    max_cte_m: float


def _rss_bytes() -> int:
    try:
        with open("/proc/self/statm") as fh:
            pages = int(fh.read().split()[1])
        import os

        return pages * os.sysconf("SC_PAGE_SIZE")
    except (OSError, ValueError, IndexError, AttributeError):
        return -1


def _long_run_reference(duration_s: float, speed_mps: float) -> Any:
    from trackmpc.reference import Reference

    per_row = 14.0 + 0.5 * math.pi * 1.5 * 2.0
    n_rows = max(1, math.ceil(duration_s * speed_mps / per_row) + 1)
    return Reference.from_shape(
        "orchard_rows", speed_mps, n_rows=n_rows, row_length_m=14.0, row_spacing_m=3.0
    )


def long_run(
    duration_s: float = 300.0,
    seed: int = 0,
    warmup_s: float = 60.0,
    with_faults: bool = True,
    trace_memory: bool = True,
    variant: str = "improved",
    clock: Any = None,
) -> LongRunResult:
    """Drive one controller for ``duration_s`` simulated seconds against a cheap synthetic plant.

    The plant is the Eq. 5 kinematic model with a fixed, non-ideal k (RK4, 4 sub-steps per
    period) on a gently undulating ground (pitch/roll as sinusoids of the position), sensed with
    RTK-like noise; the reference is an orchard serpentine long enough for the whole run.  With
    ``with_faults`` a fault is injected every 20 s, cycling through GNSS dropout (2 s: dead
    reckoning, stop, recovery), multipath jumps, a heading flip, IMU spikes, a frozen encoder, a
    bogus future timestamp and NaN fields -- so that every degraded code path runs thousands of
    times.  Nothing per step is kept except preallocated step times: what grows is the
    controller's.  The controller is what must not leak or drift, so the (expensive) simulator
    is not used; :func:`~trackmpc.analysis.reliability.study.run_closed_loop` is the full-fidelity
    alternative for short runs.  ``clock`` is the controller's (default ``time.perf_counter``;
    a fake clock makes the deadline accounting independent of the machine's load, for tests).
    """
    import gc
    import tracemalloc

    from trackmpc.control.nmpc.presets import ControllerConfig
    from trackmpc.model.kinematics import Integrator, discrete_step, wrap_angle
    from trackmpc.model.slip_map import SlipMap
    from trackmpc.model.vehicle import VehicleParams

    vehicle = VehicleParams()
    config = ControllerConfig.preset(variant)
    period = config.period_s
    reference = _long_run_reference(duration_s, 0.4)
    controller = TrackingController(vehicle, config, reference, clock=clock)
    slip_map = SlipMap(
        track_gauge_m=vehicle.track_gauge_m, contact_length_m=vehicle.contact_length_m
    )
    k_true = np.array([0.05, 0.06, 0.04, -0.06, 0.03, 0.02])
    rng = np.random.default_rng(seed)
    n = int(round(duration_s / period))
    n_warm = min(n, int(round(warmup_s / period)))
    step_ms = np.zeros(n)
    s0 = reference.sample(reference.start_time_s)
    pose = np.array([float(s0.x_m), float(s0.y_m), float(s0.theta_rad)])
    u = np.zeros(2)
    limits = config.ocp.limits
    misses = violations = max_window = 0
    max_k = max_cte = 0.0
    statuses: Counter[str] = Counter()
    frozen = np.zeros(2)
    tracing = trace_memory and not tracemalloc.is_tracing()
    if tracing:
        tracemalloc.start()
    heap0 = rss0 = -1
    wall0 = 0.0
    import time as _time

    try:
        for k in range(n):
            if k == n_warm:
                gc.collect()
                heap0 = tracemalloc.get_traced_memory()[0] if trace_memory else -1
                rss0 = _rss_bytes()
                wall0 = _time.perf_counter()
            t = k * period
            pitch = 0.05 * math.sin(2.0 * math.pi * pose[0] / 9.0)
            roll = 0.04 * math.sin(2.0 * math.pi * pose[1] / 5.0)
            noise = rng.standard_normal(7)
            values = dict(
                t_s=t,
                x_m=pose[0] + 0.01 * noise[0],
                y_m=pose[1] + 0.01 * noise[1],
                theta_rad=float(wrap_angle(pose[2] + math.radians(0.2) * noise[2])),
                pitch_rad=pitch + math.radians(0.3) * noise[3],
                roll_rad=roll + math.radians(0.3) * noise[4],
                v_sl_mps=u[0] + 0.003 * noise[5],
                v_sr_mps=u[1] + 0.003 * noise[6],
            )
            phase, kind = (t % 20.0), int(t // 20.0) % 7
            in_fault = with_faults and t >= 20.0 and phase < 2.0
            if in_fault:
                _inject(kind, phase, values, frozen, rng)
            else:
                frozen[:] = (values["v_sl_mps"], values["v_sr_mps"])
            command = controller.step(Measurement(**values))
            step_ms[k] = command.step_time_ms
            misses += bool(command.deadline_missed)
            u_new = command.u
            violations += int(command_violations(u_new, limits, initial=u)[0])
            u = u_new
            statuses[command.status.value] += 1
            est = controller.estimator
            if est is not None:
                max_window = max(max_window, est.window_length)
            max_k = max(max_k, float(np.max(np.abs(command.slip_k))))
            icr = slip_map.icr(k_true, float(u[0]), float(u[1]))
            for _ in range(4):
                pose = discrete_step(pose, u, icr, period / 4.0, pitch, roll, Integrator.RK4)
            if not in_fault and phase > 6.0:  # settled after the previous fault
                max_cte = max(max_cte, abs(float(reference.project(pose[0], pose[1], None)[1])))
        gc.collect()
        heap1 = tracemalloc.get_traced_memory()[0] if trace_memory else -1
        rss1 = _rss_bytes()
        wall = _time.perf_counter() - wall0 if n > n_warm else 0.0
    finally:
        if tracing:
            tracemalloc.stop()
    measured = step_ms[n_warm:] if n > n_warm else step_ms
    return LongRunResult(
        steps=n,
        simulated_s=n * period,
        wall_s=wall,
        deadline_misses=misses,
        step_ms={
            "mean": float(np.mean(measured)),
            "median": float(np.median(measured)),
            "p99": float(np.percentile(measured, 99)),
            "max": float(np.max(measured)),
        },
        memory_growth_bytes=(heap1 - heap0) if trace_memory and heap0 >= 0 else -1,
        rss_growth_bytes=(rss1 - rss0) if rss0 >= 0 and rss1 >= 0 else -1,
        max_window_length=max_window,
        max_abs_k=max_k,
        violations=violations,
        status_counts=dict(statuses),
        max_cte_m=max_cte,
    )


def _inject(
    kind: int, phase: float, values: dict[str, float], frozen: np.ndarray, rng: np.random.Generator
) -> None:
    """The long run's fault of the cycle (see :func:`long_run`)."""
    if kind == 0:  # GNSS dropout
        values.update(x_m=math.nan, y_m=math.nan, theta_rad=math.nan)
    elif kind == 1 and rng.random() < 0.3:  # multipath jump
        a = rng.uniform(0.0, 2.0 * math.pi)
        values["x_m"] += 0.5 * math.cos(a)
        values["y_m"] += 0.5 * math.sin(a)
    elif kind == 2 and phase < 0.5:  # heading flip
        values["theta_rad"] = float(math.remainder(values["theta_rad"] + math.pi, 2 * math.pi))
    elif kind == 3 and rng.random() < 0.3:  # IMU spike
        values["pitch_rad"] += 0.35
        values["roll_rad"] -= 0.35
    elif kind == 4:  # frozen encoder
        values["v_sl_mps"], values["v_sr_mps"] = float(frozen[0]), float(frozen[1])
    elif kind == 5 and phase < 0.1:  # one bogus far-future timestamp
        values["t_s"] = 1e9
    elif kind == 6:  # NaN in one field
        name = MEASUREMENT_FIELDS[int(phase * 10) % len(MEASUREMENT_FIELDS)]
        values[name] = math.nan
