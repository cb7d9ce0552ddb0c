"""Benchmark: the closed loop over ROS 2 (node + simulator node, lock-step) against in process.

Run:  python benchmarks/bench_ros_loop.py [--scenario paper-sim] [--duration 30] [--domain 77]

Starts ``trackmpc ros-node --scenario`` and ``trackmpc ros-sim --realtime-factor 0`` as two
processes (loopback-only DDS, :func:`trackmpc.integrations.ros.env.ros_environment`) and reports
the wall time per control step of the lock-step loop -- sensors out, the node's step (assembly,
controller, watchdog, five publications, MCAP row), the command back -- next to the in-process
loop's and the controller's own step time.  On a real vehicle only the node's part runs per period;
the simulator's part and the process start-up are outside the timing.
"""

from __future__ import annotations

import argparse
import json
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from trackmpc.integrations.ros.env import ros_environment
from trackmpc.scenario.run import run


def main(argv: list[str] | None = None) -> dict[str, float]:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenario", default="paper-sim")
    parser.add_argument("--duration", type=float, default=30.0)
    parser.add_argument("--domain", type=int, default=77)
    args = parser.parse_args(argv)
    env = ros_environment(domain_id=args.domain)
    cli = [sys.executable, "-m", "trackmpc.cli"]
    with tempfile.TemporaryDirectory() as tmp:
        node_log = Path(tmp) / "node.mcap"
        node = subprocess.Popen(
            [
                *cli,
                "ros-node",
                "--scenario",
                args.scenario,
                "--mcap",
                str(node_log),
                "--domain-id",
                str(args.domain),
            ],
            env=env,
            stderr=subprocess.DEVNULL,
        )
        try:
            sim = subprocess.run(
                [
                    *cli,
                    "ros-sim",
                    args.scenario,
                    "--duration",
                    str(args.duration),
                    "--realtime-factor",
                    "0",
                    "--json",
                    "--domain-id",
                    str(args.domain),
                ],
                env=env,
                capture_output=True,
                text=True,
                check=True,
            )
        finally:
            node.send_signal(signal.SIGTERM)
            node.wait(timeout=60)
        summary = json.loads(sim.stdout)
        from trackmpc.io.mcap import read_mcap

        controller_ms = float(np.median(read_mcap(node_log)["step_ms"]))
    steps = summary["metrics"]["steps"]
    run(args.scenario, duration_s=1.0)  # warm-up: compile / load the JIT cache
    start = time.perf_counter()
    inproc = run(args.scenario, duration_s=args.duration)
    inproc_ms = 1e3 * (time.perf_counter() - start) / len(inproc.log)
    out = {
        "ros_ms_per_step": 1e3 * summary["wall_s"] / steps,
        "inproc_ms_per_step": inproc_ms,
        "controller_step_ms_median": controller_ms,
        "lockstep_timeouts": summary["lockstep_timeouts"],
        "steps": steps,
    }
    print(
        f"{args.scenario}, {steps} steps: lock-step loop over DDS "
        f"{out['ros_ms_per_step']:.1f} ms per control step, in process {inproc_ms:.1f} ms; "
        f"controller step median {controller_ms:.2f} ms; "
        f"{summary['lockstep_timeouts']} lock-step timeouts"
    )
    return out


if __name__ == "__main__":
    main()
