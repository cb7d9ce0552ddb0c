"""Figs. 7 and 9-11 of the paper: runs tracking a reference, with their deviations.

:func:`tracking_figure` (Fig. 7, simulation): XY tracking with a zoom on the largest deviation,
tracking deviation, heading, heading deviation and the optimisation solve time per step against
the step deadline.  :func:`field_figure` (Figs. 9-11, field): XY tracking and the lateral,
longitudinal and heading deviations.  The file writers are in :mod:`trackmpc.plots.paper`.

Frames and units: world XY in m (the zoom panel: offsets from its centre in cm).  Deviations are
:func:`trackmpc.sim.metrics.deviations`, signed, in cm: the tracking deviation is the
cross-track distance to the path (+ left); the lateral (+ left) and longitudinal (+ ahead) ones are
the position error at the same time in the reference's frame.  Heading in deg (unwrapped), heading
deviation in rad, solve time in ms (log scale), time in s.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import numpy as np
from matplotlib.axes import Axes
from matplotlib.figure import Figure
from matplotlib.ticker import MaxNLocator

from trackmpc.io.runlog import RunLog
from trackmpc.plots.common import (
    REFERENCE_STYLE,
    _check_logs,
    _colours,
    _deadline_ms,
    _deviations,
    _draw_xy,
    _figure_legend,
    _line_width,
    _linestyles,
    _new_figure,
    _panel,
    _payload_text,
    _run_handles,
    _run_label,
    _scenario_name,
    _time_limits,
    _time_series,
    _xy_and_deviation_panels,
    variant_label,
)
from trackmpc.reference import Reference

__all__ = ["field_figure", "tracking_figure"]


def tracking_figure(
    logs: Mapping[str, RunLog], reference: Reference, *, title: str | None = None, zoom: bool = True
) -> Figure:
    """Fig. 7 analogue: tracking of one reference by several controller variants.

    (a) XY tracking (reference + each variant's true path), (b) tracking deviation, the signed
    cross-track distance to the path (cm, + left), (c) heading of the reference and of each
    variant (deg, unwrapped), (d) heading deviation (rad), (e) optimisation solve time per step
    (ms, log scale, one dot per step) with the step deadline (100 ms unless the run set another)
    and each variant's median and maximum; steps that missed it are marked.  With ``zoom`` a
    panel beside (a) magnifies the neighbourhood of the largest tracking deviation (marked by a
    rectangle in (a)), where centimetre deviations become visible; its axes are offsets from the
    window's centre in cm.

    Parameters
    ----------
    logs : mapping of variant name -> RunLog
        Runs of the same scenario; drawn in this order.
    reference : Reference
        The reference the runs tracked (``build(scenario).reference``).
    """
    logs = _check_logs(logs)
    colours = _colours(list(logs))
    dev = _deviations(logs, reference)

    fig = _new_figure(10.5)
    grid = fig.add_gridspec(3, 2, height_ratios=(1.25, 1.0, 1.0))
    if zoom:
        top = grid[0, :].subgridspec(1, 2, width_ratios=(2.3, 1.0))
        ax_xy = fig.add_subplot(top[0, 0])
    else:
        ax_xy = fig.add_subplot(grid[0, :])
    _draw_xy(ax_xy, logs, reference, colours)
    _panel(ax_xy, "a", "Trajectory tracking in the XY plane")
    if zoom:
        _zoom_panel(fig.add_subplot(top[0, 1]), ax_xy, logs, reference, colours, dev)

    ax_dev = fig.add_subplot(grid[1, 0])
    _time_series(
        ax_dev,
        logs,
        {n: 100.0 * d.tracking_m for n, d in dev.items()},
        colours,
        "Tracking deviation (cm)",
    )
    _panel(ax_dev, "b", "Tracking deviation (+ left of path)")

    ax_th = fig.add_subplot(grid[1, 1])
    t0, t1 = _time_limits(logs)
    first = next(iter(logs.values()))
    ax_th.plot(first["t_s"], np.degrees(first["ref_theta_rad"]), **REFERENCE_STYLE, zorder=3)
    _time_series(
        ax_th,
        logs,
        {n: np.degrees(log["true_theta_rad"]) for n, log in logs.items()},
        colours,
        "Heading θ (deg)",
        zero_line=False,
    )
    _panel(ax_th, "c", "Heading tracking")

    ax_hd = fig.add_subplot(grid[2, 0])
    _time_series(
        ax_hd, logs, {n: d.heading_rad for n, d in dev.items()}, colours, "Heading deviation (rad)"
    )
    _panel(ax_hd, "d", "Heading deviation")

    ax_t = fig.add_subplot(grid[2, 1])
    _solve_time_panel(ax_t, logs, colours)
    ax_t.set_xlim(t0, t1)
    _panel(ax_t, "e", "Optimisation solve time per step")

    handles, labels = _run_handles(logs, colours, reference=True)
    _figure_legend(fig, handles, labels)
    fig.suptitle(
        title
        or f"{_scenario_name(logs)}{_payload_text(logs)}: trajectory tracking (Fig. 7 analogue)",
        fontsize=12,
    )
    return fig


def _zoom_panel(
    ax: Axes,
    ax_xy: Axes,
    logs: Mapping[str, RunLog],
    reference: Reference,
    colours: Mapping[str, str],
    dev: Mapping[str, Any],
) -> None:
    """Magnify the XY neighbourhood of the largest |tracking deviation| of any run."""
    from matplotlib.patches import Rectangle

    best = (-1.0, 0.0, 0.0, 0.0)
    for name, log in logs.items():
        d = np.abs(np.asarray(dev[name].tracking_m, dtype=float))
        if np.any(np.isfinite(d)):
            k = int(np.nanargmax(d))
            if d[k] > best[0]:
                best = (
                    float(d[k]),
                    float(log["true_x_m"][k]),
                    float(log["true_y_m"][k]),
                    float(log["t_s"][k]),
                )
    worst, cx, cy, tk = best
    half = max(0.01, 3.0 * worst)  # the deviation spans a sixth of the window
    pts = reference.points
    # Offsets from the window's centre in cm: short tick labels that never run into each
    # other (absolute coordinates in m need five or six digits at this magnification).
    ax.plot(100 * (pts[:, 0] - cx), 100 * (pts[:, 1] - cy), **REFERENCE_STYLE, zorder=3)
    width = _line_width(logs) + 0.4
    styles = _linestyles(list(logs))
    for name, log in logs.items():
        ax.plot(
            100 * (log["true_x_m"] - cx),
            100 * (log["true_y_m"] - cy),
            color=colours[name],
            linestyle=styles[name],
            linewidth=width,
        )
    ax.set_xlim(-100 * half, 100 * half)
    ax.set_ylim(-100 * half, 100 * half)
    ax.set_aspect("equal", adjustable="box")
    ax.xaxis.set_major_locator(MaxNLocator(5, symmetric=True))
    ax.yaxis.set_major_locator(MaxNLocator(5, symmetric=True))
    ax.set_xlabel(f"X − {cx:.2f} m (cm)")
    ax.set_ylabel(f"Y − {cy:.2f} m (cm)")
    ax.tick_params(labelsize=8)
    ax.set_title(
        f"(a\u2032) Zoom: largest deviation\n({100 * worst:.1f} cm at t = {tk:.0f} s)",
        loc="left",
        fontsize=10,
    )
    ax.grid(True, linewidth=0.5, alpha=0.4)
    ax_xy.add_patch(
        Rectangle(
            (cx - half, cy - half),
            2 * half,
            2 * half,
            fill=False,
            edgecolor="0.25",
            linewidth=1.0,
            zorder=5,
        )
    )


def _solve_time_panel(ax: Axes, logs: Mapping[str, RunLog], colours: Mapping[str, str]) -> None:
    deadline = _deadline_ms(logs)
    lowest = math.inf
    stats = []
    for name, log in logs.items():
        solve = np.asarray(log["solve_ms"], dtype=float)
        shown = np.where(solve > 0, solve, np.nan)  # 0 = no solve (fallback): not on a log axis
        if np.any(np.isfinite(shown)):
            lowest = min(lowest, float(np.nanmin(shown)))
            stats.append((name, float(np.nanmedian(shown)), float(np.nanmax(shown))))
        ax.plot(
            log["t_s"],
            shown,
            linestyle="none",
            marker=".",
            markersize=2.5,
            alpha=0.6,
            color=colours[name],
            label=_run_label(name, log),
        )
        missed = np.asarray(log["deadline_missed"], dtype=bool)
        if np.any(missed):
            ax.plot(
                log["t_s"][missed],
                np.full(int(missed.sum()), deadline),
                linestyle="none",
                marker="v",
                color=colours[name],
                markersize=5,
            )
    ax.axhline(deadline, color="#CC0000", linestyle="--", linewidth=1.2)
    ax.annotate(
        f"deadline {deadline:g} ms",
        xy=(0.01, deadline),
        xycoords=("axes fraction", "data"),
        xytext=(0, -3),
        textcoords="offset points",
        va="top",
        fontsize=8,
        color="#CC0000",
    )
    for i, (name, median, peak) in enumerate(stats):
        ax.annotate(
            f"{variant_label(name)}: median {median:.2g}, max {peak:.3g} ms",
            xy=(0.99, 0.97 - 0.075 * i),
            xycoords="axes fraction",
            ha="right",
            va="top",
            fontsize=7.5,
            color=colours[name],
        )
    ax.set_yscale("log")
    bottom = min(lowest / 2 if math.isfinite(lowest) else deadline / 1e3, deadline / 10)
    # put the deadline just below the stacked median/max labels (log axis: fractions of decades)
    frac = max(0.45, 0.97 - 0.075 * len(stats) - 0.06)
    top = 10 ** (math.log10(bottom) + (math.log10(deadline) - math.log10(bottom)) / frac)
    ax.set_ylim(bottom, top)
    ax.set_xlabel("Time (s)")
    ax.set_ylabel("Solve time (ms, log)")


def field_figure(
    logs: Mapping[str, RunLog], reference: Reference, title: str | None = None
) -> Figure:
    """Figs. 9-11 analogue: a field run's tracking and its deviations.

    (a) XY tracking, (b) the true deviation across and (c) along the path (cm; the position
    error at the same time in the reference frame, + left / + ahead -- not the global |E_y| /
    |E_x| of the field tables) and (d) heading deviation (rad), against time.  ``title``
    defaults to the scenario name and payload.
    """
    logs = _check_logs(logs)
    colours = _colours(list(logs))
    fig = _new_figure(7.6)
    _xy_and_deviation_panels(
        fig,
        logs,
        reference,
        colours,
        "Tracking in the XY plane",
        (
            (
                "Deviation across the path, true (+ left)",
                "Across the path (cm)",
                "lateral_m",
                100.0,
                "b",
            ),
            (
                "Deviation along the path, true (+ ahead)",
                "Along the path (cm)",
                "longitudinal_m",
                100.0,
                "c",
            ),
            ("Heading deviation", "Heading deviation (rad)", "heading_rad", 1.0, "d"),
        ),
    )

    handles, labels = _run_handles(logs, colours, reference=True)
    _figure_legend(fig, handles, labels)
    fig.suptitle(
        title
        or f"{_scenario_name(logs)}{_payload_text(logs)}: field tracking (Figs. 9-11 analogue)",
        fontsize=12,
    )
    return fig
