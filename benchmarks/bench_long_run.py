"""Benchmark: one controller driven for a long time -- deadline misses, memory growth, state bounds.

Run:  python benchmarks/bench_long_run.py [--minutes 60] [--no-faults] [--no-trace] [--json]

The improved controller tracks an orchard serpentine against the cheap synthetic plant of
:func:`trackmpc.analysis.reliability.long_run` (Eq. 5 kinematics with a non-ideal k on undulating
ground, RTK/IMU noise) with a fault injected every 20 s (GNSS dropout with stop and recovery,
multipath, heading flip, IMU spikes, frozen encoder, bogus timestamp, NaN fields).  60 minutes =
36,000 control steps.  Memory growth is measured from the end of a 1-minute warm-up to the end of
the run: the Python heap with tracemalloc (which slows the run ~2x; ``--no-trace`` to time it
without) and the resident set size.  Targets: 0 deadline misses, 0 limit violations, heap growth
below a few MB, the estimator window never above its length, |k| within ``max_slip_parameter``.
"""

from __future__ import annotations

import argparse
import json
import time

from trackmpc.analysis.reliability import long_run


def main(argv: list[str] | None = None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--minutes", type=float, default=60.0)
    parser.add_argument("--warmup-minutes", type=float, default=1.0)
    parser.add_argument("--variant", default="improved")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--no-faults", action="store_true")
    parser.add_argument("--no-trace", action="store_true", help="no tracemalloc (faster)")
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    args = parser.parse_args(argv)
    start = time.perf_counter()
    r = long_run(
        60.0 * args.minutes,
        seed=args.seed,
        warmup_s=60.0 * args.warmup_minutes,
        with_faults=not args.no_faults,
        trace_memory=not args.no_trace,
        variant=args.variant,
    )
    total = time.perf_counter() - start
    out = {
        "steps": r.steps,
        "simulated_s": r.simulated_s,
        "wall_s": total,
        "wall_after_warmup_s": r.wall_s,
        "deadline_misses": r.deadline_misses,
        "violations": r.violations,
        "step_ms": r.step_ms,
        "heap_growth_mb": r.memory_growth_bytes / 2**20 if r.memory_growth_bytes >= 0 else None,
        "rss_growth_mb": r.rss_growth_bytes / 2**20 if r.rss_growth_bytes >= 0 else None,
        "max_window_length": r.max_window_length,
        "max_abs_k": r.max_abs_k,
        "max_cte_cm": 100.0 * r.max_cte_m,
        "status_counts": r.status_counts,
    }
    if args.json:
        print(json.dumps(out))
        return out
    heap = "n/a" if out["heap_growth_mb"] is None else f"{out['heap_growth_mb']:.3f} MB"
    rss = "n/a" if out["rss_growth_mb"] is None else f"{out['rss_growth_mb']:.3f} MB"
    print(
        f"{r.steps} steps ({r.simulated_s / 60:.0f} simulated min, {args.variant}, faults "
        f"{'off' if args.no_faults else 'on'}) in {total:.1f} s wall"
    )
    print(
        f"deadline misses {r.deadline_misses}, limit violations {r.violations}; step time mean "
        f"{r.step_ms['mean']:.2f} ms, median {r.step_ms['median']:.2f} ms, "
        f"p99 {r.step_ms['p99']:.2f} ms, max {r.step_ms['max']:.2f} ms"
    )
    print(f"memory growth after warm-up: heap {heap} (tracemalloc), RSS {rss}")
    print(
        f"estimator window max {r.max_window_length}, max |k| {r.max_abs_k:.3f} m; max "
        f"cross-track error outside faults {100 * r.max_cte_m:.1f} cm; "
        f"statuses {r.status_counts}"
    )
    return out


if __name__ == "__main__":
    main()
