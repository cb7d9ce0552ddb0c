"""Controller benchmark (``trackmpc bench``): per-step and OCP solve times in closed loop.

A closed-loop run of the ``paper-sim`` scenario (kinematic plant with hidden slip, sensor noise)
with any registered controller (default ``improved``), for ``steps`` control steps (at most the
path's: 1293 for ``paper-sim``; beyond its end the vehicle would stand still, timing nothing).
For an NMPC preset every OCP the controller solves is recorded and re-solved afterwards with
IPOPT from the same initial guess, so both solvers see exactly the same problems; other
controllers report their whole-step times.  Times are wall-clock on this machine (shared and
noisy: compare ratios within one run, not across machines).

JSON keys (``trackmpc bench --json``): ``step_ms`` (``median``, ``p99``, ``max``, ``mean``),
``deadline_misses``, ``steps``, ``variant``, ``kind``; for NMPC presets also ``ocp_ms``,
``ipopt_ocp_ms``, ``iterations`` (mean/max of the real-time solver), ``ipopt_iterations``,
``relative_cost_gap_vs_ipopt``, ``solver``, ``qp_solver``, ``jit``.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from typing import Any

import numpy as np

from trackmpc._validate import reject
from trackmpc.control.nmpc.config import SolverKind
from trackmpc.control.nmpc.controller import TrackingController
from trackmpc.control.nmpc.ocp import OcpParameters, OcpSolution, TrackingOcp
from trackmpc.fastfn import jit_available
from trackmpc.scenario.run import controller_config, prepare, run_setup

__all__ = ["run_benchmark"]


def _stats(values: list[float] | np.ndarray) -> dict[str, float]:
    v = np.asarray(values, dtype=float)
    return {
        "median": float(np.median(v)),
        "p99": float(np.percentile(v, 99)),
        "max": float(np.max(v)),
        "mean": float(np.mean(v)),
    }


def run_benchmark(
    steps: int = 1000,
    variant: str = "improved",
    scenario: str = "paper-sim",
    ipopt: bool = True,
    progress: Callable[[float], None] | None = None,
) -> dict[str, Any]:
    """Run the benchmark and return the JSON-ready result (see the module docstring)."""
    from trackmpc.control.registry import resolve

    if resolve(variant).kind != "nmpc":
        return _other_controller(steps, variant, scenario, progress)
    _, setup = prepare(scenario)
    duration = _checked_duration(setup, steps, scenario)
    config = controller_config(setup, variant)
    recorded: list[tuple[OcpParameters, np.ndarray, OcpSolution]] = []

    def observe(params: OcpParameters, guess: np.ndarray, solution: OcpSolution) -> None:
        recorded.append((params, np.array(guess), solution))

    controller = TrackingController(
        setup.controller_vehicle, config, setup.reference, solve_observer=observe
    )
    log = run_setup(setup, controller, progress=progress, duration_s=duration).log
    ocp_ms = [1e3 * s.solve_time_s for _, _, s in recorded]
    result: dict[str, Any] = {
        "scenario": scenario,
        "variant": variant,
        "kind": "nmpc",
        "steps": len(log),
        "solver": config.ocp.solver.value,
        "qp_solver": config.ocp.qp_solver.value,
        "jit": jit_available(),
        "ocp_ms": _stats(ocp_ms),
        "step_ms": _stats(log["step_ms"]),
        "deadline_misses": int(np.sum(log["deadline_missed"])),
        "iterations": {
            "mean": float(np.mean([s.iterations for _, _, s in recorded])),
            "max": int(np.max([s.iterations for _, _, s in recorded])),
        },
    }
    if ipopt:
        ocp = TrackingOcp(config.ocp, _slip_map(setup))
        times, its, gaps = [], [], []
        for params, guess, solution in recorded:
            start = time.perf_counter()
            ref = ocp.solve(params, guess, solver=SolverKind.IPOPT)
            times.append(1e3 * (time.perf_counter() - start))
            its.append(ref.iterations)
            gaps.append(abs(solution.cost - ref.cost) / max(abs(ref.cost), 1e-12))
        result["ipopt_ocp_ms"] = _stats(times)
        result["ipopt_iterations"] = {"mean": float(np.mean(its)), "max": int(np.max(its))}
        result["relative_cost_gap_vs_ipopt"] = {
            "median": float(np.median(gaps)),
            "max": float(np.max(gaps)),
        }
    return result


def _other_controller(
    steps: int, variant: str, scenario: str, progress: Callable[[float], None] | None
) -> dict[str, Any]:
    """Whole-step times of a controller that is not an NMPC preset (no OCP to re-solve)."""
    from trackmpc.control.registry import resolve

    _, setup = prepare(scenario)
    duration = _checked_duration(setup, steps, scenario)
    log = run_setup(setup, variant, progress=progress, duration_s=duration).log
    return {
        "scenario": scenario,
        "variant": variant,
        "kind": resolve(variant).kind,
        "steps": len(log),
        "step_ms": _stats(log["step_ms"]),
        "deadline_misses": int(np.sum(log["deadline_missed"])),
    }


def _checked_duration(setup: Any, steps: int, scenario: str) -> float:
    """``steps`` control periods (s), refused beyond the end of the scenario's path: past it
    the vehicle stands at the end, and standing steps (no solve) would time nothing."""
    most = int(math.floor(setup.reference.end_time_s / setup.period_s + 1e-9))
    if not 1 <= steps <= most:
        reject(
            "run_benchmark",
            "steps",
            steps,
            f"an integer in [1, {most}]: the control steps of {scenario}'s path "
            f"({setup.reference.end_time_s:.1f} s at {setup.period_s} s)",
        )
    return steps * setup.period_s


def _slip_map(setup: Any) -> Any:
    from trackmpc.model.slip_map import SlipMap

    v = setup.controller_vehicle
    return SlipMap(track_gauge_m=v.track_gauge_m, contact_length_m=v.contact_length_m)
