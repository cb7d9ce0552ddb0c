"""The fault-study figure: per case, the tracking deviation over time with and without the fault
(:func:`plot_fault_study`)."""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from trackmpc.analysis.reliability.evaluate import TRACKING_STATUSES, FaultResult
from trackmpc.formatting import format_number
from trackmpc.plots.common import _save
from trackmpc.sim.metrics import deviations

__all__ = ["plot_fault_study"]


def _cm(value: float) -> str:
    return format_number(value, 2, missing="-")


def plot_fault_study(results: Sequence[FaultResult], path: str | Path, dpi: float = 120.0) -> Path:
    """One summary figure: per case, the tracking deviation over time with and without the
    fault, the fault window and the steps that were not normal tracking.  Written atomically
    (PNG/SVG/PDF by the suffix, PNG without one)."""
    path = Path(path)
    fmt = path.suffix.lstrip(".").lower() or "png"
    if not path.suffix:
        path = path.with_suffix(".png")
    n = max(1, len(results))
    cols = 2
    rows = math.ceil(n / cols)
    fig = Figure(figsize=(11.0, 1.9 * rows + 0.6), dpi=dpi, layout="constrained")
    FigureCanvasAgg(fig)
    axes = fig.subplots(rows, cols, squeeze=False, sharex=True)
    for ax, r in zip(axes.ravel(), results):
        if r.log is None or r.reference is None:
            continue
        t = np.asarray(r.log["t_s"])
        dev = 100.0 * np.abs(deviations(r.log, r.reference).tracking_m)
        degraded = ~np.isin(r.log["status"], [s.value for s in TRACKING_STATUSES])
        ax.fill_between(
            t,
            0,
            1,
            where=degraded,
            transform=ax.get_xaxis_transform(),
            color="tab:orange",
            alpha=0.25,
            linewidth=0,
        )
        t0, t1 = r.fault_window_s
        if math.isfinite(t0):
            ax.axvspan(
                t0,
                min(t1, float(t[-1])),
                ymin=0.93,
                ymax=1.0,
                color="tab:red",
                alpha=0.6,
                linewidth=0,
            )
        if r.baseline_log is not None:
            base = 100.0 * np.abs(deviations(r.baseline_log, r.reference).tracking_m)
            ax.plot(r.baseline_log["t_s"], base, color="0.6", linewidth=0.8)
        ax.plot(t, dev, color="tab:blue", linewidth=0.9)
        ax.set_title(
            f"{r.name}: mean {_cm(r.mean_cm)} cm, max {_cm(r.max_cm)} cm "
            f"(fault-free {_cm(r.baseline_mean_cm)} / {_cm(r.baseline_max_cm)})",
            fontsize=8,
        )
        ax.set_ylabel("dev. (cm)", fontsize=7)
        ax.tick_params(labelsize=7)
    for ax in axes.ravel()[len(results) :]:
        ax.set_visible(False)
    for ax in axes[-1]:
        ax.set_xlabel("t (s)", fontsize=7)
    fig.suptitle(
        "Fault study: tracking deviation with the fault (blue) and fault-free (grey); "
        "fault window (red bar), steps not tracking normally (shaded)",
        fontsize=9,
    )
    return _save(fig, path, fmt, dpi)
