"""Benchmark: controller step and OCP solve times in closed loop (issue 3).

Run:  python benchmarks/bench_controller.py [--steps 1000] [--json]
(the same as ``trackmpc bench``).  Targets on the 2-core machine: OCP median <= 0.3 ms, whole
step p99 <= 2 ms, zero deadline misses.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _stats import format_row

from trackmpc.analysis.bench import run_benchmark


def main(argv: list[str] | None = None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=1000)
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args(argv)
    result = run_benchmark(steps=args.steps)
    if args.json:
        print(json.dumps(result, indent=2))
        return result
    for key, label in (
        ("ocp_ms", "OCP (Gauss-Newton SQP + DAQP)"),
        ("step_ms", "whole step"),
        ("ipopt_ocp_ms", "OCP (IPOPT, same problems)"),
    ):
        print(format_row(label, {**result[key], "n": result["steps"]}))
    print(
        f"deadline misses {result['deadline_misses']}, mean iterations "
        f"{result['iterations']['mean']:.1f} (IPOPT {result['ipopt_iterations']['mean']:.1f}), "
        f"median relative cost gap to IPOPT {result['relative_cost_gap_vs_ipopt']['median']:.1e}"
    )
    return result


if __name__ == "__main__":
    main()
