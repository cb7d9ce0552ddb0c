"""Profile: where one control step's time goes, part by part, inside the bench's closed loop.

Run:  python benchmarks/profile_step.py [--variant adaptive] [--scenario paper-sim]
                                        [--duration 100] [--json]

Every part below is timed where it runs -- between plant steps, with the caches the simulator
leaves behind -- by wrapping the controller's own objects (this instance only) with a
``perf_counter`` pair; the wrappers add ~0.5 us per call, so the whole step reads a little
slower than in ``trackmpc bench``.  Printed per part: calls per control step and the median /
p99 of one call (ms).  Parts nest (the law contains the OCP), so they do not add up.
"""

from __future__ import annotations

import argparse
import json
import time
from collections.abc import Callable
from typing import Any

import numpy as np

from trackmpc.control.nmpc.controller import TrackingController
from trackmpc.scenario.run import controller_config, prepare, run_setup


def _timed(owner: Any, name: str, label: str, store: dict[str, list[float]]) -> None:
    """Replace ``owner.name`` (an instance attribute) by a timed wrapper."""
    inner: Callable[..., Any] = getattr(owner, name)
    times = store.setdefault(label, [])

    def wrapper(*args: Any, **kwargs: Any) -> Any:
        start = time.perf_counter()
        try:
            return inner(*args, **kwargs)
        finally:
            times.append(time.perf_counter() - start)

    setattr(owner, name, wrapper)


def profile(variant: str, scenario: str, duration_s: float) -> dict[str, Any]:
    """Run the closed loop once with the parts timed; the JSON-ready result."""
    _, setup = prepare(scenario)
    config = controller_config(setup, variant)
    c = TrackingController(setup.controller_vehicle, config, setup.reference)
    store: dict[str, list[float]] = {}
    law = c._law
    parts = [
        (c, "_step", "whole step (without the reference clock)"),
        (c, "_dead_reckon", "dead-reckoning prediction"),
        (c._screen, "screen", "measurement screen"),
        (c, "_update_estimator", "slip estimator update + guard"),
        (c._tracking, "update", "tracking-loss projection"),
        (law, "compute", "NMPC law (horizon, feed-forward, OCP)"),
        (law.reference, "horizon", "reference horizon look-up"),
        (law.ocp, "solve", "OCP solve"),
        (c, "_command", "rate limit + Command"),
    ]
    if getattr(law, "_slip_horizon", None) is not None:
        parts.append((law, "_slip_horizon", "slip-aware horizon (compiled)"))
    else:
        parts += [
            (law, "feedforward", "feed-forward (Eqs. 7-10)"),
            (law, "input_reference", "input reference"),
        ]
    for owner, name, label in parts:
        _timed(owner, name, label, store)
    log = run_setup(setup, c, duration_s=duration_s).log
    steps = len(log)
    out: dict[str, Any] = {
        "variant": variant,
        "scenario": scenario,
        "steps": steps,
        "step_ms_median": float(np.median(log["step_ms"])),
        "parts": {},
    }
    for label, times in store.items():
        t = 1e3 * np.asarray(times) if times else np.zeros(1)
        out["parts"][label] = {
            "calls_per_step": len(times) / steps,
            "median_ms": float(np.median(t)),
            "p99_ms": float(np.percentile(t, 99)),
        }
    return out


def main(argv: list[str] | None = None) -> dict[str, Any]:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--variant", default="adaptive")
    parser.add_argument("--scenario", default="paper-sim")
    parser.add_argument("--duration", type=float, default=100.0, help="simulated s")
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    args = parser.parse_args(argv)
    out = profile(args.variant, args.scenario, args.duration)
    if args.json:
        print(json.dumps(out))
        return out
    print(
        f"{out['variant']} on {out['scenario']}: {out['steps']} steps, whole step median "
        f"{out['step_ms_median']:.3f} ms (Command.step_time_ms, wrappers included)"
    )
    print(f"{'part':45s} {'calls/step':>10s} {'median ms':>10s} {'p99 ms':>8s}")
    for label, p in out["parts"].items():
        print(f"{label:45s} {p['calls_per_step']:10.2f} {p['median_ms']:10.4f} {p['p99_ms']:8.4f}")
    return out


if __name__ == "__main__":
    main()
