"""Benchmark: per-pose terrain and reference look-ups used inside the closed-loop simulator.

Run:  python benchmarks/bench_terrain.py [--calls N] [--json]

Times single scalar calls (one pose per call, as the plants and the controller make them) of
``Terrain.resting_pose`` / ``attitude`` / ``ground_height_under`` on every terrain kind, and of
``Reference.sample`` / ``horizon`` / ``project`` (scalar with a hint, and one vectorised call over
2000 points of a ~300 m run).  Prints median / p99 / max in microseconds (ms for the batch call).

Targets: resting_pose <= 15 us (flat, plane), <= 30 us (sinusoid, random, grid); horizon(12 steps)
<= 20 us; vectorised project over 2000 points on a 300 m path <= 50 ms.
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np

from trackmpc.model.vehicle import VehicleParams
from trackmpc.reference import reference_from_shape
from trackmpc.terrain import (
    CompositeTerrain,
    FlatTerrain,
    GridTerrain,
    PlaneTerrain,
    RandomTerrain,
    SinusoidTerrain,
)


def terrains() -> dict[str, object]:
    rng = np.random.default_rng(0)
    sinus = SinusoidTerrain(
        components=[
            (0.05, 8.0, 13.0, 0.3),
            (0.02, 3.0, float("inf"), 1.0),
            (0.03, float("inf"), 5.0, 0.0),
        ]
    )
    return {
        "flat": FlatTerrain(),
        "plane": PlaneTerrain(slope_x=0.08, slope_y=-0.05, height_m=0.4),
        "sinusoid (3 waves)": sinus,
        "random (100 m, l=2 m)": RandomTerrain(amplitude_m=0.05, correlation_length_m=2.0, seed=3),
        "grid (201x201)": GridTerrain(rng.normal(0.0, 0.02, (201, 201)), (-50.0, -50.0), 0.5),
        "composite (plane+sinus)": CompositeTerrain((PlaneTerrain(slope_x=0.05), sinus)),
    }


def time_calls(fn, args_list) -> np.ndarray:
    """Wall time (s) of each call ``fn(*args)`` (one call per sample)."""
    for args in args_list[:50]:  # warm caches
        fn(*args)
    out = np.empty(len(args_list))
    clock = time.perf_counter
    for i, args in enumerate(args_list):
        t0 = clock()
        fn(*args)
        out[i] = clock() - t0
    return out


def stats_us(samples_s: np.ndarray, scale: float = 1e6) -> dict[str, float]:
    v = scale * np.asarray(samples_s)
    return {
        "median": float(np.median(v)),
        "p99": float(np.percentile(v, 99)),
        "max": float(np.max(v)),
        "n": int(v.size),
    }


def row(name: str, st: dict[str, float], unit: str = "us") -> str:
    return (
        f"{name:<52s} median {st['median']:9.2f} {unit}  p99 {st['p99']:9.2f} {unit}  "
        f"max {st['max']:9.2f} {unit}  (n={st['n']})"
    )


def main(argv: list[str] | None = None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--calls", type=int, default=5000)
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args(argv)
    n = args.calls
    rng = np.random.default_rng(1)
    vehicle = VehicleParams()
    poses = [
        (float(x), float(y), float(t))
        for x, y, t in zip(rng.uniform(-40, 40, n), rng.uniform(-40, 40, n), rng.uniform(-4, 4, n))
    ]
    results: dict[str, dict[str, float]] = {}
    lines = []

    for name, terrain in terrains().items():
        for method in ("patch_plane", "corners"):
            label = f"resting_pose {name} [{method}]"
            results[label] = stats_us(
                time_calls(
                    lambda x, y, t, terrain=terrain, method=method: terrain.resting_pose(
                        x, y, t, vehicle, method
                    ),
                    poses,
                )
            )
            lines.append(row(label, results[label]))
        label = f"attitude {name}"
        results[label] = stats_us(
            time_calls(lambda x, y, t, terrain=terrain: terrain.attitude(x, y, t, vehicle), poses)
        )
        lines.append(row(label, results[label]))

    ref = reference_from_shape("orchard_rows", 1.0, n_rows=6, row_length_m=50.0, row_spacing_m=3.0)
    t_query = [(float(t),) for t in rng.uniform(ref.start_time_s - 1, ref.end_time_s + 1, n)]
    for label, fn in (
        ("Reference.sample (scalar)", lambda t: ref.sample(t)),
        ("Reference.horizon (12 steps)", lambda t: ref.horizon(t, 12, 0.1)),
    ):
        results[label] = stats_us(time_calls(fn, t_query))
        lines.append(row(label, results[label]))

    s_true = rng.uniform(0.0, ref.length_m, n)
    at = ref.sample_at_s(s_true)
    off = rng.normal(0.0, 0.2, n)
    qx = at.x_m - off * np.sin(at.theta_rad)
    qy = at.y_m + off * np.cos(at.theta_rad)
    hint = s_true + rng.normal(0.0, 0.1, n)
    proj_args = [(float(a), float(b), float(h)) for a, b, h in zip(qx, qy, hint)]
    for label, fn in (
        (
            "Reference.project (scalar, hint, 5 m window)",
            lambda x, y, h: ref.project(x, y, s_hint_m=h),
        ),
        (
            "Reference.project (scalar, hint, 1 m window)",
            lambda x, y, h: ref.project(x, y, s_hint_m=h, window_m=1.0),
        ),
        ("Reference.project (scalar, global)", lambda x, y, h: ref.project(x, y)),
    ):
        results[label] = stats_us(time_calls(fn, proj_args))
        lines.append(row(label, results[label]))

    m = 2000
    bx, by, bh = qx[:m], qy[:m], hint[:m]
    reps = 30
    for label, fn in (
        ("Reference.project (2000 pts, hints)", lambda: ref.project(bx, by, s_hint_m=bh)),
        ("Reference.project (2000 pts, global)", lambda: ref.project(bx, by)),
    ):
        results[label] = stats_us(time_calls(fn, [()] * reps), scale=1e3)
        lines.append(row(label, results[label], unit="ms"))

    print(f"reference: {ref!r}")
    if args.json:
        print(json.dumps(results, indent=2))
    else:
        print("\n".join(lines))
    return results


if __name__ == "__main__":
    main()
