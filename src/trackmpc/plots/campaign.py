"""The figure of a campaign report: the distribution of one indicator per variant, one panel per
grid point (:func:`campaign_distribution_png`, used by
:func:`trackmpc.analysis.campaign.campaign_report`).

Axes and titles name the indicator in words
(:func:`~trackmpc.analysis.campaign.labels.indicator_label`), not by its column name.
"""

from __future__ import annotations

import io
import itertools
import math
from collections.abc import Sequence

import numpy as np
import pandas as pd
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from trackmpc.analysis.campaign.labels import indicator_label

__all__ = ["campaign_distribution_figure", "campaign_distribution_png"]


def campaign_distribution_png(
    df: pd.DataFrame, grid: Sequence[str], variants: Sequence[str], indicator: str, title: str
) -> bytes:
    """:func:`campaign_distribution_figure` as PNG bytes."""
    fig = campaign_distribution_figure(df, grid, variants, indicator, title)
    buf = io.BytesIO()
    fig.savefig(buf, format="png")
    return buf.getvalue()


def campaign_distribution_figure(
    df: pd.DataFrame, grid: Sequence[str], variants: Sequence[str], indicator: str, title: str
) -> Figure:
    """Box + strip plot of ``indicator`` per variant, one panel per grid point.

    ``df`` holds the rows of one scenario (the results table's columns); with two grid keys the
    panels are a grid (columns: the first key's values, rows: the second's).  The y axis is
    labelled with the indicator in words.
    """
    uniq = {k: list(dict.fromkeys(df[k])) for k in grid}
    if len(grid) == 2:  # rows: the second key (e.g. soil), columns: the first (e.g. payload)
        ncols, nrows = len(uniq[grid[0]]), len(uniq[grid[1]])
        cells = [((c, r), {grid[0]: c, grid[1]: r}) for r in uniq[grid[1]] for c in uniq[grid[0]]]
    else:
        combos = list(itertools.product(*(uniq[k] for k in grid))) if grid else [()]
        ncols = min(len(combos), max(1, math.ceil(math.sqrt(len(combos)))))
        nrows = math.ceil(len(combos) / ncols)
        cells = [(combo, dict(zip(grid, combo))) for combo in combos]
    fig = Figure(
        figsize=(
            1.0 + max(3.0, 0.6 * len(variants)) * ncols,
            0.8 + (2.8 + 0.2 * len(grid)) * nrows,
        ),
        dpi=110,
        layout="constrained",
    )
    FigureCanvasAgg(fig)
    axes = fig.subplots(nrows, ncols, squeeze=False, sharey="row" if len(grid) <= 2 else False)
    jitter = np.random.default_rng(0)
    for i, (_, where) in enumerate(cells):
        ax = axes[i // ncols][i % ncols]
        sel = np.ones(len(df), dtype=bool)
        for k, v in where.items():
            sel &= (df[k] == v).to_numpy()
        data = []
        for variant in variants:
            v = pd.to_numeric(
                df.loc[sel & (df["variant"] == variant).to_numpy(), indicator], errors="coerce"
            ).to_numpy(dtype=float)
            data.append(v[np.isfinite(v)])
        pos = np.arange(1, len(variants) + 1)
        nonempty = [j for j, d in enumerate(data) if d.size]
        if nonempty:
            ax.boxplot(
                [data[j] for j in nonempty],
                positions=pos[nonempty],
                widths=0.6,
                showfliers=False,
                medianprops={"color": "black"},
            )
        for j, d in enumerate(data):
            ax.scatter(
                pos[j] + jitter.uniform(-0.18, 0.18, d.size),
                d,
                s=9,
                alpha=0.55,
                color=f"C{j % 10}",
                zorder=3,
            )
        ax.set_xticks(pos)
        ax.set_xticklabels(variants, rotation=35, ha="right", fontsize=8)
        ax.set_xlim(0.4, len(variants) + 0.6)
        ax.set_title(
            "\n".join(f"{k.rsplit('.', 1)[-1]} = {v}" for k, v in where.items()) or "all runs",
            fontsize=9,
        )
        ax.grid(True, axis="y", alpha=0.3)
        if i % ncols == 0:
            ax.set_ylabel(indicator_label(indicator), fontsize=9)
    for j in range(len(cells), nrows * ncols):
        axes[j // ncols][j % ncols].set_visible(False)
    fig.suptitle(title, fontsize=10)
    return fig
