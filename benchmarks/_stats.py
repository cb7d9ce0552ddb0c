"""Timing statistics shared by the benchmarks (median / p99 / max in milliseconds)."""

from __future__ import annotations

import numpy as np


def summary_ms(samples_s: list[float] | np.ndarray) -> dict[str, float]:
    """Median, p99 and max of wall-time samples given in seconds, returned in ms."""
    ms = 1e3 * np.asarray(samples_s, dtype=float)
    return {
        "median": float(np.median(ms)),
        "p99": float(np.percentile(ms, 99)),
        "max": float(np.max(ms)),
        "n": int(ms.size),
    }


def format_row(name: str, stats: dict[str, float]) -> str:
    return (
        f"{name:<38s} median {stats['median']:8.3f} ms   p99 {stats['p99']:8.3f} ms   "
        f"max {stats['max']:8.3f} ms   (n={stats['n']})"
    )
