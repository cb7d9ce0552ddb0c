"""The figure of the error budget (:mod:`trackmpc.analysis.budget`): each disturbance's share.

Two panels (lateral and heading deviation) with a pair of horizontal bars per disturbance: the
share of the error that goes away without it, ``share(X) = (E_all - E_all_but_X) / E_all`` in %,
of the measured (GNSS/INS) deviation and of the true one (hatched).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from trackmpc.analysis.budget import BudgetResult
from trackmpc.plots.common import save_figure

__all__ = ["plot_budget"]


def plot_budget(result: BudgetResult, path: str | Path) -> Path:
    """Horizontal bar chart of the shares (measured lateral and heading; true ones hatched),
    written atomically as PNG or SVG; returns the path."""
    names = [r.name for r in result.rows]
    y = np.arange(len(names))
    fig = Figure(figsize=(8.0, 0.42 * len(names) + 1.8))
    axes = fig.subplots(1, 2, sharey=True)
    for ax, (meas, true, title) in zip(
        axes,
        (
            ("measured_lateral_cm", "lateral_cm", "lateral deviation"),
            ("measured_heading_rad", "heading_rad", "heading deviation"),
        ),
    ):
        ax.barh(
            y - 0.2,
            [100 * r.share[meas] for r in result.rows],
            height=0.4,
            color="#0072B2",
            label="measured (GNSS/INS)",
        )
        ax.barh(
            y + 0.2,
            [100 * r.share[true] for r in result.rows],
            height=0.4,
            color="#E69F00",
            hatch="//",
            label="true",
        )
        ax.axvline(0.0, color="black", linewidth=0.8)
        ax.set_title(title)
        ax.set_xlabel("share of the error removed without it (%)")
        ax.grid(axis="x", alpha=0.3)
    axes[0].set_yticks(y, names)
    axes[0].invert_yaxis()
    axes[0].legend(loc="lower right", fontsize=8)
    fig.suptitle(
        f"Error budget: {result.scenario}, {result.controller} "
        f"({len(result.seeds)} seeds; all on: measured lateral "
        f"{result.all_on['measured_lateral_cm']:.1f} cm, heading "
        f"{result.all_on['measured_heading_rad']:.3f} rad)",
        fontsize=10,
    )
    fig.tight_layout()
    return save_figure(fig, path)
