"""Benchmark: step time of every baseline and of the ``improved`` NMPC in closed loop (issue 12).

Run:  python benchmarks/bench_baselines.py [--scenario paper-sim] [--controllers a,b] [--json]

Each controller runs the whole scenario once (``paper-sim``: about 1,300 steps at 10 Hz); the
step time is the supervisor's own measurement of every ``step()`` (``Command.step_time_ms``:
screen, law, shaping, limits).  Target on the 2-core machine: MPPI's step p99 <= 10 ms (1,000
rollouts over 2 s).  A benchmark, not a test: the numbers depend on the machine and its load.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _stats import format_row, summary_ms

from trackmpc.scenario.run import run

CONTROLLERS = ("improved", "pure-pursuit", "stanley", "kanayama", "mppi")
MPPI_P99_TARGET_MS = 10.0


def bench(scenario: str, controllers: tuple[str, ...]) -> dict[str, dict[str, float]]:
    """``{controller: {"median", "p99", "max", "n"}}`` of the step time (ms)."""
    out = {}
    for name in controllers:
        log = run(scenario, controller=name).log
        out[name] = summary_ms(np.asarray(log["step_ms"], dtype=float) / 1e3)
    return out


def main(argv: list[str] | None = None) -> dict[str, dict[str, float]]:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenario", default="paper-sim")
    parser.add_argument("--controllers", default=",".join(CONTROLLERS))
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args(argv)
    result = bench(args.scenario, tuple(args.controllers.split(",")))
    if args.json:
        print(json.dumps(result, indent=2))
        return result
    print(f"step time over a closed-loop {args.scenario} run")
    for name, stats in result.items():
        print(format_row(name, stats))
    if "mppi" in result:
        p99 = result["mppi"]["p99"]
        verdict = "met" if p99 <= MPPI_P99_TARGET_MS else "NOT met"
        print(f"MPPI step p99 {p99:.2f} ms: target <= {MPPI_P99_TARGET_MS:.0f} ms {verdict}")
    return result


if __name__ == "__main__":
    main()
