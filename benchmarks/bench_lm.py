"""Benchmark: one LM slip-estimator update on a 2 s window (20 samples, <= 50 iterations).

Run:  python benchmarks/bench_lm.py [--updates N]

Drives the estimator over a synthetic weaving run with the paper's sensor noise (RTK 1 cm,
heading 0.2 deg, attitude 0.5 deg) and times every update (warm-started, as on the vehicle) and,
for comparison, cold starts from m0 = 0.  Target (issue 2): median <= 2 ms on the 2-core machine.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _stats import format_row, summary_ms

from trackmpc.estimation.lm import LMConfig, LMSlipEstimator, SlipSample, WindowData
from trackmpc.model.kinematics import Integrator, discrete_step
from trackmpc.model.slip_map import SlipMap


def synthetic_samples(n: int, seed: int = 0) -> list[SlipSample]:
    rng = np.random.default_rng(seed)
    slip_map = SlipMap()
    k_true = np.array([0.06, 0.05, 0.04, -0.06, 0.03, 0.02])
    t = np.arange(n) * 0.1
    d = 0.12 * np.sin(0.7 * t) + 0.08 * np.sin(1.9 * t + 1.0)
    u = np.stack([0.35 + d, 0.35 - d], axis=1)
    pose = np.zeros(3)
    samples = [SlipSample(0.0, pose.copy(), u[0])]
    for i in range(1, n):
        icr = slip_map.icr(k_true, u[i, 0], u[i, 1])
        for _ in range(10):
            pose = discrete_step(pose, u[i], icr, 0.01, 0.0, 0.0, Integrator.RK4)
        noisy = pose + rng.normal(0.0, [0.01, 0.01, np.deg2rad(0.2)])
        samples.append(SlipSample(t[i], noisy, u[i], *rng.normal(0.0, np.deg2rad(0.5), 2)))
    return samples


def main(argv: list[str] | None = None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--updates", type=int, default=1000)
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args(argv)
    samples = synthetic_samples(args.updates + 20)
    results = {}
    for label, config in (
        ("paper (prior_weight=0)", LMConfig()),
        ("robust (prior_weight=0.1)", LMConfig(prior_weight=0.1)),
    ):
        est = LMSlipEstimator(SlipMap(), config)
        est.fit(WindowData.from_samples(samples[:20]))  # compile outside the timing
        warm, iterations = [], []
        for s in samples:
            est.add_sample(s)
            t0 = time.perf_counter()
            r = est.update()
            dt = time.perf_counter() - t0
            if r.updated:
                warm.append(dt)
                iterations.append(r.iterations)
        cold = []
        for i in range(0, len(samples) - 20, 10):
            data = WindowData.from_samples(samples[i : i + 20])
            t0 = time.perf_counter()
            est.fit(data)
            cold.append(time.perf_counter() - t0)
        results[label] = {
            "warm_update_ms": summary_ms(warm),
            "cold_fit_ms": summary_ms(cold),
            "mean_iterations": float(np.mean(iterations)),
        }
    if args.json:
        print(json.dumps(results, indent=2))
    else:
        for label, r in results.items():
            print(format_row(f"{label} warm update", r["warm_update_ms"]))
            print(format_row(f"{label} cold fit", r["cold_fit_ms"]))
            print(f"{'':<38s} mean iterations {r['mean_iterations']:.1f}")
    return results


if __name__ == "__main__":
    main()
