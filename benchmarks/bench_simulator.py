"""Benchmark: simulated time / wall time of the closed loop, and of the simulated world alone.

Run:  python benchmarks/bench_simulator.py [--scenario field-100kg] [--duration 120]
                                           [--variant improved] [--kernel both] [--json]

A field scenario with the dynamic track-terrain plant (500 Hz internal integration), sensors
and actuators -- the calibrated ones (``field-noload``, ``field-50kg``, ``field-100kg``) with
every disturbance on: lever arm, correlated RTK error, latency, float episodes, ISO 8608
roughness, ruts, patchy soil evaluated per contact element, drive imperfections.  Reported:

* the real-time factor of the whole closed loop (``trackmpc.scenario.run.run_setup``: controller,
world,
  logging), from wall time and from process CPU time (the machine is shared: the load average
  at the start is printed, and CPU time is the better measure of this program's own cost);
* per control step (0.1 s simulated), wall time median / p99 / max, split into the controller
  and the world (plant + sensors + actuators), from a second, identical loop;
* the real-time factor of the world alone (its share of that loop).

Both implementations of the dynamic plant's sub-step loop are measured in the same run by
default (``plant.kernel``: ``numpy``, the reference, and ``compiled``), so their ratio is
meaningful on a loaded machine.  Compilation of the CasADi functions is done before the timing
(it is cached on disk after the first run on a machine).  Target: >= 50 for the world with every
disturbance on; the closed loop adds the controller's own cost (``trackmpc bench``).
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

from trackmpc.scenario.run import make_controller, prepare, run_setup
from trackmpc.sim.world import SimulatedVehicle

sys.path.insert(0, str(Path(__file__).parent))
from _stats import summary_ms


def timed_loop(setup, variant: str) -> dict[str, np.ndarray]:
    """Per-step wall times (s) of the controller and of the world, the closed loop's order."""
    world = SimulatedVehicle(setup)
    controller = make_controller(setup, variant)
    n = int(np.floor(setup.duration_s / setup.period_s + 1e-9))
    ctrl, rest = np.empty(n), np.empty(n)
    clock = time.perf_counter
    for k in range(n):
        t0 = clock()
        m = world.measure(k * setup.period_s, setup.period_s)
        t1 = clock()
        command = controller.step(m)
        t2 = clock()
        world.advance(command.u, setup.period_s)
        t3 = clock()
        ctrl[k], rest[k] = t2 - t1, (t1 - t0) + (t3 - t2)
    return {"controller": ctrl, "world": rest}


def measure(scenario: str, duration_s: float, variant: str, kernel: str) -> dict:
    """Real-time factors and step times of one scenario with one plant kernel."""
    overrides = {"plant": {"kernel": kernel}} if kernel != "numpy" else None
    sc, setup = prepare(scenario, duration_s=duration_s, overrides=overrides)
    run_setup(replace(setup, duration_s=1.0), variant)  # warm-up: compile / load the JIT
    load = os.getloadavg()[0]
    wall0, cpu0 = time.perf_counter(), time.process_time()
    log = run_setup(setup, variant).log
    wall, cpu = time.perf_counter() - wall0, time.process_time() - cpu0
    sim_time = len(log) * setup.period_s
    steps = timed_loop(setup, variant)
    total = steps["controller"] + steps["world"]
    return {
        "scenario": scenario,
        "plant": sc.plant.model,
        "kernel": kernel,
        "variant": variant,
        "simulated_s": sim_time,
        "load_average": load,
        "closed_loop": {
            "wall_s": wall,
            "cpu_s": cpu,
            "realtime_factor": sim_time / wall,
            "realtime_factor_cpu": sim_time / cpu,
        },
        "step_ms": summary_ms(total),
        "controller_ms": summary_ms(steps["controller"]),
        "world_ms": summary_ms(steps["world"]),
        "world_realtime_factor": sim_time / float(np.sum(steps["world"])),
    }


def report(result: dict) -> None:
    """Print one measurement."""
    cl, s, c, w = (
        result["closed_loop"],
        result["step_ms"],
        result["controller_ms"],
        result["world_ms"],
    )
    print(
        f"{result['scenario']} ({result['plant']} plant, kernel {result['kernel']}, "
        f"{result['variant']}), {result['simulated_s']:.0f} s simulated, load average "
        f"{result['load_average']:.1f} on {os.cpu_count()} cores"
    )
    print(
        f"  closed loop: {cl['wall_s']:.1f} s wall -> real-time factor "
        f"{cl['realtime_factor']:.1f} ({cl['realtime_factor_cpu']:.1f} from CPU time "
        f"{cl['cpu_s']:.1f} s)"
    )
    print(
        f"  per control step: median {s['median']:.2f} ms, p99 {s['p99']:.2f} ms, max "
        f"{s['max']:.2f} ms (controller median {c['median']:.2f} ms, world median "
        f"{w['median']:.2f} ms)"
    )
    print(
        f"  world alone (plant + sensors + actuators): real-time factor "
        f"{result['world_realtime_factor']:.1f}"
    )


def main(argv: list[str] | None = None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenario", default="field-100kg")
    parser.add_argument("--duration", type=float, default=120.0)
    parser.add_argument("--variant", default="improved")
    parser.add_argument(
        "--kernel",
        choices=["numpy", "compiled", "both"],
        default="both",
        help="dynamic plant kernel(s) to measure (plant.kernel)",
    )
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    args = parser.parse_args(argv)
    kernels = ["numpy", "compiled"] if args.kernel == "both" else [args.kernel]
    if prepare(args.scenario)[0].plant.model != "dynamic":
        kernels = ["numpy"]  # the kernel is the dynamic plant's
    results = {k: measure(args.scenario, args.duration, args.variant, k) for k in kernels}
    out: dict = {"runs": results}
    if len(results) == 2:
        out["world_speedup_compiled"] = (
            results["compiled"]["world_realtime_factor"] / results["numpy"]["world_realtime_factor"]
        )
    if args.json:
        print(json.dumps(out, indent=2))
        return out
    for result in results.values():
        report(result)
    if "world_speedup_compiled" in out:
        print(f"compiled / numpy world speed: {out['world_speedup_compiled']:.2f}x")
    return out


if __name__ == "__main__":
    main()
