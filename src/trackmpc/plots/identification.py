"""The goodness-of-fit figure of an offline slip identification
(:func:`trackmpc.estimation.identify.identify_slip`): predicted against measured window increments,
with the identified k and the ideal k = 0."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from matplotlib.figure import Figure

from trackmpc.estimation.identify import Identification, log_windows, window_increments
from trackmpc.estimation.lm import N_PARAMS, LMConfig, LMSlipEstimator
from trackmpc.io.runlog import RunLog

__all__ = ["fit_figure"]


def fit_figure(result: Identification, log: RunLog) -> Any:
    """Goodness of fit: predicted vs measured window increments, fitted k and ideal k = 0.

    Returns a ``matplotlib.figure.Figure`` (no pyplot state); save it with ``savefig``.
    """
    estimator = LMSlipEstimator(
        result.slip_map, LMConfig(window_samples=result.config.window_samples)
    )
    windows = [
        w
        for w, _ in log_windows(
            log, result.config.window_samples, estimator, None, result.config.require_excitation
        )
    ]
    measured, fitted = window_increments(windows, result.slip_map, result.overall.k)
    _, ideal = window_increments(windows, result.slip_map, np.zeros(N_PARAMS))
    fig = Figure(figsize=(11, 3.8), layout="constrained")
    axes = fig.subplots(1, 3)
    titles = ("forward increment (m)", "lateral increment (m)", "heading change (rad)")
    for j, ax in enumerate(axes):
        lo = float(min(measured[:, j].min(), fitted[:, j].min(), ideal[:, j].min()))
        hi = float(max(measured[:, j].max(), fitted[:, j].max(), ideal[:, j].max()))
        ax.plot([lo, hi], [lo, hi], color="0.6", lw=1, label="measured = predicted")
        ax.scatter(
            measured[:, j], ideal[:, j], s=8, color="tab:red", alpha=0.5, label="ideal ICR (k = 0)"
        )
        ax.scatter(
            measured[:, j], fitted[:, j], s=8, color="tab:blue", alpha=0.7, label="identified k"
        )
        ax.set_xlabel(f"measured {titles[j]}")
        ax.set_ylabel("predicted")
    axes[0].legend(loc="upper left", fontsize=8)
    fit = result.overall
    fig.suptitle(
        f"Slip identification over {fit.windows} windows of "
        f"{result.config.window_samples} samples\nRMS position residual "
        f"{100 * fit.rms_position_m:.2f} cm (ideal {100 * fit.ideal_rms_position_m:.2f}"
        f" cm), heading {math.degrees(fit.rms_heading_rad):.2f} deg "
        f"(ideal {math.degrees(fit.ideal_rms_heading_rad):.2f} deg)",
        fontsize=10,
    )
    return fig
