"""Benchmark: campaign throughput (runs per minute) with 1 and 2 local workers and Dask on 2.

Run:  python benchmarks/bench_campaign.py [--seeds 2] [--duration S] [--json]

Takes a handful of runs of the built-in ``paper-question`` campaign at its run size (the
field-50kg scenario, full duration, 50 kg on compacted orchard soil, all five variants x
``--seeds`` seeds) and runs them three times into fresh folders:

* ``local, 1 worker`` (in this process),
* ``local, 2 workers`` (``ProcessPoolExecutor``, spawned processes),
* ``dask, 2 workers`` (a ``LocalCluster`` of 2 worker processes, 1 thread each).

Each time includes what a user pays for a fresh campaign: worker start-up, imports and the
CasADi JIT compilation in every worker process (about 5 s, once per process).  Reported: wall
time, runs per minute, speed-up over 1 worker, the mean compute time per run (the table's
``wall_s``), and the Dask overhead against the local pool with the same number of workers.  The
three tables are also checked to be identical (timing columns excluded).

``cpu_s`` of the table (CPU time each run got in its worker) shows how much of a slow-down comes
from start-up or from other load on the machine: ``CPU use`` = the runs' total CPU time /
(workers x wall time); near 100 % means the workers were busy with runs all along.
"""

from __future__ import annotations

import argparse
import json
import logging
import tempfile
import time
from pathlib import Path

import pandas as pd

from trackmpc.analysis.campaign import TIMING_COLUMNS, load_campaign, run_campaign


def _spec(seeds: int, duration_s: float | None):
    paper = load_campaign("paper-question")
    data = paper.model_dump()
    data.update(
        name="bench-campaign",
        grid={"payload.mass_kg": [50], "plant.soil": ["compacted_orchard"]},
        seeds={"count": seeds, "base": paper.seeds.base},
    )
    if duration_s is not None:
        data["duration_s"] = duration_s
    return load_campaign(data)


def _timed(spec, out: Path, **kwargs) -> tuple[float, pd.DataFrame]:
    t0 = time.perf_counter()
    df = run_campaign(spec, out, **kwargs)
    return time.perf_counter() - t0, df


def main(argv: list[str] | None = None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=2, help="seeds per variant (default 2)")
    parser.add_argument(
        "--duration",
        type=float,
        default=None,
        help="run duration in s (default: the scenario's, as in the campaign)",
    )
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.WARNING)
    logging.getLogger("distributed").setLevel(logging.WARNING)
    spec = _spec(args.seeds, args.duration)
    n = spec.n_runs
    configs = [
        ("local, 1 worker", {"backend": "local", "workers": 1}),
        ("local, 2 workers", {"backend": "local", "workers": 2}),
        ("dask, 2 workers", {"backend": "dask", "workers": 2}),
    ]
    results: dict[str, dict] = {}
    tables = []
    with tempfile.TemporaryDirectory() as tmp:
        for i, (label, kwargs) in enumerate(configs):
            wall, df = _timed(spec, Path(tmp) / f"run{i}", **kwargs)
            tables.append(df.drop(columns=list(TIMING_COLUMNS)))
            results[label] = {
                "runs": n,
                "wall_s": wall,
                "runs_per_min": 60.0 * n / wall,
                "mean_run_s": float(df["wall_s"].mean()),
                "mean_run_cpu_s": float(df["cpu_s"].mean()),
                # CPU the workers got / (workers x wall): < 1 means start-up,
                # idle workers or other load on the machine
                "cpu_utilisation": float(df["cpu_s"].sum()) / (kwargs["workers"] * wall),
                "failed": int((df["status"] != "ok").sum()),
                "steps_per_run": float(df["steps"].astype(float).mean()),
            }
    base = results["local, 1 worker"]
    for r in results.values():
        r["speedup_vs_1"] = base["wall_s"] / r["wall_s"]
    local2, dask2 = results["local, 2 workers"], results["dask, 2 workers"]
    overhead = {
        "wall_s": dask2["wall_s"] - local2["wall_s"],
        "relative": dask2["wall_s"] / local2["wall_s"] - 1.0,
        "per_run_s": (dask2["wall_s"] - local2["wall_s"]) / n,
    }
    identical = all(t.equals(tables[0]) for t in tables[1:])
    out = {
        "runs": n,
        "steps_per_run": base["steps_per_run"],
        "configs": results,
        "dask_overhead": overhead,
        "tables_identical": identical,
    }
    if args.json:
        print(json.dumps(out, indent=2))
        return out
    print(
        f"campaign throughput: {n} runs of paper-question size "
        f"({base['steps_per_run']:.0f} control steps each), fresh folders, times include "
        "worker start-up and JIT"
    )
    for label, r in results.items():
        print(
            f"  {label:<18s} wall {r['wall_s']:7.1f} s   {r['runs_per_min']:6.1f} runs/min   "
            f"speed-up {r['speedup_vs_1']:4.2f}x   per run {r['mean_run_s']:5.2f} s wall "
            f"{r['mean_run_cpu_s']:5.2f} s CPU   CPU use {100 * r['cpu_utilisation']:3.0f} %   "
            f"failed {r['failed']}"
        )
    print(
        f"  dask overhead vs local pool (2 workers): {overhead['wall_s']:+.1f} s "
        f"({100 * overhead['relative']:+.0f} %, {overhead['per_run_s']:+.2f} s per run)"
    )
    print(f"  tables identical across backends (timing columns excluded): {identical}")
    return out


if __name__ == "__main__":
    main()
