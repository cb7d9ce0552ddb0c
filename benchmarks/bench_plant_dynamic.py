"""Benchmark: the dynamic truth plant (trackmpc.sim.plant_dynamic) alone.

Run:  python benchmarks/bench_plant_dynamic.py [--duration S] [--json]

Drives the plant through a weaving, turning manoeuvre (track speeds 0.1-0.5 m/s, a pivot and a
reversal every 20 s) for ``--duration`` simulated seconds at the default 500 Hz sub-step, and
times every ``step`` call with ``perf_counter_ns``.  Reported per sub-step (call time / number
of sub-steps of the call): median, p99 and max in microseconds, and the real-time factor
(simulated time / wall time).  Cases: flat ground and an undulating terrain (attitude re-read
every 10 ms through ``Terrain.resting_pose``), each with step calls of 2 ms (one sub-step per
call), 10 ms and 100 ms.  Target: well under 50 us per sub-step, i.e. >= 20x real time for the
whole closed loop with the plant as its bulk.
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np

from trackmpc.model.vehicle import VehicleParams
from trackmpc.scenario.spec import build, load_scenario
from trackmpc.sim.plant_dynamic import DynamicPlant
from trackmpc.terrain import FlatTerrain, SinusoidTerrain


def track_speeds(t_s: float) -> np.ndarray:
    """Weaving turns with a pivot and a reversal every 20 s (m/s)."""
    phase = t_s % 20.0
    if 14.0 <= phase < 16.0:
        return np.array([-0.5, 0.5])  # pivot
    if 16.0 <= phase < 17.0:
        return np.array([-0.3, -0.3])  # reverse
    return np.array([0.3 + 0.2 * np.sin(0.8 * t_s), 0.3 + 0.2 * np.cos(0.6 * t_s)])


def run_case(plant: DynamicPlant, duration_s: float, dt_s: float) -> dict[str, float]:
    n_sub = max(1, int(np.ceil(dt_s / plant.substep_s - 1e-9)))
    n_calls = round(duration_s / dt_s)
    state = plant.initial_state(np.zeros(3))
    samples = np.empty(n_calls)
    clock = time.perf_counter_ns
    wall0 = time.perf_counter()
    for i in range(n_calls):
        u = track_speeds(i * dt_s)
        t0 = clock()
        state = plant.step(state, u, dt_s).state
        samples[i] = (clock() - t0) * 1e-3 / n_sub
    wall = time.perf_counter() - wall0
    if not state.is_finite():
        raise RuntimeError("plant state became non-finite")
    return {
        "dt_s": dt_s,
        "substeps_per_call": n_sub,
        "median_us": float(np.median(samples)),
        "p99_us": float(np.percentile(samples, 99)),
        "max_us": float(np.max(samples)),
        "realtime_factor": duration_s / wall,
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=60.0, help="simulated seconds per case")
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    args = parser.parse_args()
    vehicle = VehicleParams().with_payload(50.0)
    terrains = {
        "flat": FlatTerrain(),
        "undulating": SinusoidTerrain(components=((0.05, 4.0, 9.0, 0.0), (0.03, 13.0, 3.0, 1.0))),
    }
    results = {}
    for name, terrain in terrains.items():
        plant = DynamicPlant(vehicle, terrain)
        plant.step(plant.initial_state(np.zeros(3)), np.array([0.1, 0.2]), 0.1)  # warm-up
        for dt_s in (0.002, 0.01, 0.1):
            results[f"{name}/dt={dt_s:g}s"] = run_case(plant, args.duration, dt_s)
    field = build(load_scenario("field-noload")).plant  # heterogeneous soil, rough terrain
    field = DynamicPlant(vehicle, field.terrain, field.soil, variation=field.variation)
    field.step(field.initial_state(np.zeros(3)), np.array([0.1, 0.2]), 0.1)
    results["field-noload/dt=0.02s"] = run_case(field, args.duration, 0.02)
    if args.json:
        print(json.dumps({"duration_s": args.duration, "cases": results}))
        return
    print(f"DynamicPlant, {args.duration:g} s turning manoeuvre per case, 500 Hz sub-steps")
    for key, r in results.items():
        print(
            f"{key:<24s} per sub-step: median {r['median_us']:6.1f} us  p99 {r['p99_us']:6.1f} us"
            f"  max {r['max_us']:7.1f} us   real-time factor {r['realtime_factor']:6.1f}x"
        )


if __name__ == "__main__":
    main()
