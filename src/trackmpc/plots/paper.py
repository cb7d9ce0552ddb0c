"""The figures of the paper (Figs. 6-11) from a built scenario and run logs.

Fig. 6 (:func:`reference_figure`): the reference over its terrain; Fig. 7
(:func:`tracking_figure`): tracking by several variants, with the solve times; Fig. 8
(:func:`commands_figure`): track speed commands and increments with the limits; Figs. 9-11
(:func:`field_figure`): a field run's lateral, longitudinal and heading deviations.  Each has a
``plot_*`` writer; the panels are listed in :mod:`trackmpc.plots`.

Units follow the paper: positions in m, position deviations in cm, heading in deg and heading
deviation in rad, solve time in ms.  Deviations are :func:`trackmpc.metrics.deviations` (signed).
"""

from __future__ import annotations

import itertools
import math
import string
from collections.abc import Iterator, Mapping
from pathlib import Path
from typing import Any, cast

import numpy as np
from matplotlib.axes import Axes
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.collections import QuadMesh
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.ticker import MaxNLocator

from trackmpc.plots.common import (
    _END_COLOUR,
    _LIMIT_STYLE,
    _LINE_WIDTH,
    _START_COLOUR,
    _WIDTH_IN,
    DEFAULT_DPI,
    REFERENCE_STYLE,
    _check_logs,
    _colours,
    _deadline_ms,
    _deviations,
    _draw_xy,
    _figure_legend,
    _legend,
    _limit_values,
    _line_width,
    _new_figure,
    _panel,
    _payload_text,
    _resolve_path,
    _run_handles,
    _run_label,
    _save,
    _scenario_name,
    _time_limits,
    _time_series,
    _xy_and_deviation_panels,
    _xy_axes,
    variant_label,
)
from trackmpc.reference import Reference
from trackmpc.sim.runlog import RunLog

__all__ = [
    "commands_figure",
    "field_figure",
    "plot_commands",
    "plot_field",
    "plot_reference",
    "plot_tracking",
    "reference_figure",
    "tracking_figure",
]


# ------------------------------------------------------------------------------- Fig. 6


def _panel_letters() -> Iterator[str]:
    """a, b, ..., z, then a2, b2, ... (a figure may have more panels than letters)."""
    for i in itertools.count():
        yield string.ascii_lowercase[i % 26] + ("" if i < 26 else str(i // 26 + 1))


def reference_figure(setup: Any, *, title: str | None = None, grid_points: int = 70) -> Figure:
    """Fig. 6 analogue: the reference of a built scenario over its terrain.

    (a) 3-D reference on the terrain surface (height sampled on a ``grid_points`` square grid
    around the path; vertical scale exaggerated), (b) XY projection over terrain-height contours
    with start and end markers, (c) the reference's roll and pitch preview (deg) against time,
    with the arc length on the top axis.

    Parameters
    ----------
    setup : trackmpc.scenario.SimulationSetup
        Uses ``setup.reference``, ``setup.terrain`` and ``setup.name``.
    """
    from matplotlib import colormaps
    from matplotlib.colors import ListedColormap
    from mpl_toolkits.mplot3d import Axes3D  # (the import registers the 3-D projection)

    reference: Reference = setup.reference
    terrain = setup.terrain
    name = getattr(setup, "name", None) or "unnamed scenario"
    pts, z = reference.points, reference.z_m
    lo_xy, hi_xy = pts.min(axis=0), pts.max(axis=0)
    extent = (hi_xy - lo_xy) + 2 * max(1.0, 0.08 * float(np.max(hi_xy - lo_xy)))
    extent = np.maximum(extent, 0.35 * extent.max())  # a long thin path: show more terrain
    centre = 0.5 * (lo_xy + hi_xy)
    gx = np.linspace(centre[0] - extent[0] / 2, centre[0] + extent[0] / 2, grid_points)
    gy = np.linspace(centre[1] - extent[1] / 2, centre[1] + extent[1] / 2, grid_points)
    X, Y = np.meshgrid(gx, gy)
    Z = np.asarray(terrain.height(X, Y), dtype=float)
    zmin, zmax = float(min(Z.min(), z.min())), float(max(Z.max(), z.max()))
    if zmax - zmin < 1e-6:  # flat ground: give the axes and the colour scale some range
        zmin, zmax = zmin - 0.05, zmax + 0.05
    zpad = 0.05 * (zmax - zmin)
    cmap = ListedColormap(colormaps["YlGn"](np.linspace(0.12, 0.7, 256)), name="terrain-light")
    sx, sy = float(np.ptp(gx)), float(np.ptp(gy))

    # Manual layout (inches): constrained layout mis-sizes 3-D axes.  Row 1: the 3-D view and a
    # colour bar; row 2: (b) with the path's own aspect ratio (clipped) and (c) beside it.
    width = _WIDTH_IN
    left_b, w_b = 0.75, 3.45
    h_b = float(np.clip(w_b * sy / sx, 1.7, 3.0))
    h_a, bottom, gap, top = 3.8, 0.6, 0.8, 0.45
    height = bottom + h_b + gap + h_a + top
    fig = Figure(figsize=(width, height), dpi=DEFAULT_DPI)
    FigureCanvasAgg(fig)

    def rect(x: float, y: float, w: float, h: float) -> tuple[float, float, float, float]:
        return (x / width, y / height, w / width, h / height)

    ax3 = cast(
        Axes3D,
        fig.add_axes(
            rect(0.0, bottom + h_b + gap - 0.25, width - 1.0, h_a + 0.25), projection="3d"
        ),
    )
    ax3.computed_zorder = False
    surface = ax3.plot_surface(
        X,
        Y,
        Z,
        cmap=cmap,
        vmin=zmin,
        vmax=zmax,
        alpha=0.8,
        linewidth=0,
        antialiased=False,
        rcount=grid_points,
        ccount=grid_points,
        zorder=1,
    )
    surface.set_rasterized(True)  # keeps an SVG small; the path and the text stay vectors
    lift = 0.01 * (zmax - zmin)
    ax3.plot(pts[:, 0], pts[:, 1], z + lift, color="black", linewidth=1.6, zorder=5)
    ax3.scatter(
        [pts[0, 0]],
        [pts[0, 1]],
        [z[0] + lift],
        color=_START_COLOUR,
        s=40,
        zorder=6,
        depthshade=False,
        edgecolors="black",
    )
    ax3.scatter(
        [pts[-1, 0]],
        [pts[-1, 1]],
        [z[-1] + lift],
        color=_END_COLOUR,
        marker="s",
        s=40,
        zorder=6,
        depthshade=False,
        edgecolors="black",
    )
    ax3.set_box_aspect((sx, sy, 0.25 * max(sx, sy)), zoom=1.25)
    ax3.set_zlim(zmin - zpad, zmax + zpad)
    ax3.set_xlabel("X (m)", labelpad=4)
    ax3.set_ylabel("Y (m)", labelpad=4)
    ax3.set_zlabel("Z (m)", labelpad=3)
    ax3.tick_params(labelsize=8, pad=0)
    ax3.zaxis.set_major_locator(MaxNLocator(4))
    ax3.view_init(elev=28, azim=-62)
    fig.text(
        0.08 / width * 9,
        (bottom + h_b + gap + h_a) / height,
        "(a) 3-D reference over the terrain (vertical scale exaggerated)",
        fontsize=10.5,
        va="bottom",
    )
    cax = fig.add_axes(rect(width - 1.05, bottom + h_b + gap + 0.6, 0.14, h_a - 1.2))
    bar = fig.colorbar(surface, cax=cax)
    bar.set_label("Terrain height (m)")
    cast(QuadMesh, bar.solids).set_alpha(1.0)  # a colorbar of a mappable has its solids

    axy = fig.add_axes(rect(left_b, bottom, w_b, h_b))
    axy.contourf(X, Y, Z, levels=14, cmap=cmap, vmin=zmin, vmax=zmax, alpha=0.8)
    axy.plot(pts[:, 0], pts[:, 1], color="black", linewidth=1.6)
    closed = float(np.hypot(*(pts[-1] - pts[0]))) < 0.02 * float(max(sx, sy))
    ends = [(pts[-1], _END_COLOUR, "s", "start / end" if closed else "end")]
    if not closed:
        ends.insert(0, (pts[0], _START_COLOUR, "o", "start"))
    for (px, py), colour, marker, text in ends:
        axy.plot(
            px,
            py,
            marker=marker,
            color=colour,
            markersize=7,
            linestyle="none",
            markeredgecolor="black",
            zorder=4,
        )
        axy.annotate(
            text,
            xy=(px, py),
            xytext=(0, 6),
            textcoords="offset points",
            ha="center",
            va="bottom",
            fontsize=8,
            zorder=5,
            bbox={"boxstyle": "round,pad=0.15", "fc": "white", "ec": "none", "alpha": 0.75},
        )
    axy.grid(True, linewidth=0.5, alpha=0.4)
    _xy_axes(axy, np.column_stack([gx[[0, -1]], gy[[0, -1]]]), "datalim")

    left_c = left_b + w_b + 0.95
    axa = fig.add_axes(rect(left_c, bottom, width - left_c - 0.2, h_b - 0.45))
    t = reference.t_s
    axa.plot(
        t,
        np.degrees(reference.roll_rad),
        color="#0072B2",
        linewidth=_LINE_WIDTH,
        label="Roll γ (+ left up)",
    )
    axa.plot(
        t,
        np.degrees(reference.pitch_rad),
        color="#D55E00",
        linewidth=_LINE_WIDTH,
        label="Pitch β (+ nose down)",
    )
    axa.axhline(0.0, color="0.6", linewidth=0.8, zorder=0)
    axa.grid(True, linewidth=0.5, alpha=0.4)
    axa.set_xlabel("Time (s)")
    axa.set_ylabel("Angle (deg)")
    axa.set_xlim(float(t[0]), float(t[-1]))
    angles = np.degrees(np.concatenate([reference.roll_rad, reference.pitch_rad]))
    lo, hi = float(np.min(angles)), float(np.max(angles))
    pad = max(0.5, hi - lo)
    axa.set_ylim(min(lo, 0.0) - 0.05 * pad, max(hi, 0.0) + 0.32 * pad)  # room for the legend
    s = reference.s_m
    top_axis = axa.secondary_xaxis("top", functions=(_interp_extrap(t, s), _interp_extrap(s, t)))
    top_axis.set_xlabel("Arc length (m)", fontsize=9, labelpad=2)
    top_axis.tick_params(labelsize=8)
    _legend(axa, loc="upper center", ncol=2, fontsize=8)
    for x_in, text in (
        (left_b, "(b) XY projection"),
        (left_c, "(c) Roll and pitch along the path"),
    ):
        fig.text(x_in / width, (bottom + h_b + 0.08) / height, text, fontsize=10.5, va="bottom")

    fig.suptitle(
        title or f"{name}: reference trajectory and terrain (Fig. 6 analogue)",
        fontsize=12,
        y=1.0 - 0.12 / height,
        va="top",
    )
    return fig


def _interp_extrap(xp: np.ndarray, fp: np.ndarray) -> Any:
    """Monotone piecewise-linear map with linear extrapolation (for a secondary axis)."""
    xp = np.asarray(xp, dtype=float)
    fp = np.asarray(fp, dtype=float)
    lo = (fp[1] - fp[0]) / (xp[1] - xp[0])
    hi = (fp[-1] - fp[-2]) / (xp[-1] - xp[-2])

    def f(x: Any) -> np.ndarray:
        x = np.asarray(x, dtype=float)
        y = np.interp(x, xp, fp)
        y = np.where(x < xp[0], fp[0] + (x - xp[0]) * lo, y)
        return np.where(x > xp[-1], fp[-1] + (x - xp[-1]) * hi, y)

    return f


# ------------------------------------------------------------------------------- Fig. 7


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
    for name, log in logs.items():
        ax.plot(
            100 * (log["true_x_m"] - cx),
            100 * (log["true_y_m"] - cy),
            color=colours[name],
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


# ------------------------------------------------------------------------------- Fig. 8


def commands_figure(logs: Mapping[str, RunLog], *, title: str | None = None) -> Figure:
    """Fig. 8 analogue: track speed commands and their increments with the limits.

    Small multiples, so that no variant hides another: for each variant (in the order of
    ``logs``) one row with its left and right track speed command (m/s) and ``±max_speed_mps``,
    and one row with its left and right increment per control step ``Δv_k = v_k - v_(k-1)``
    (from 0 before the first step, as :mod:`trackmpc.metrics` counts it) and
    ``±max_increment_mps``.  Panels are lettered row by row; rows of the same kind share their
    y-axis limits.  The limits come from each log's metadata (defaults 0.6 and 0.1 m/s, Table 2).
    """
    logs = _check_logs(logs)
    colours = _colours(list(logs))
    vmax = _limit_values(logs, "max_speed_mps", 0.6)
    dvmax = _limit_values(logs, "max_increment_mps", 0.1)
    values: dict[tuple[str, str, bool], np.ndarray] = {}
    for name, log in logs.items():
        for column in ("cmd_v_sl_mps", "cmd_v_sr_mps"):
            v = np.asarray(log[column], dtype=float)
            values[(name, column, False)] = v
            values[(name, column, True)] = np.diff(v, prepend=0.0)

    def bound(increment: bool, limits: list[float]) -> float:
        data = max(
            (
                float(np.nanmax(np.abs(v)))
                for (_, _, inc), v in values.items()
                if inc == increment and np.any(np.isfinite(v))
            ),
            default=0.0,
        )
        return max(max(limits, default=0.0), data) * (1.5 if increment else 1.15)

    n = len(logs)
    fig = _new_figure(1.3 + 3.5 * n)
    axes = fig.subplots(2 * n, 2, sharex=True, squeeze=False)
    letters = _panel_letters()
    sides = (("cmd_v_sl_mps", "left", "sl"), ("cmd_v_sr_mps", "right", "sr"))
    for i, (name, log) in enumerate(logs.items()):
        for row, increment in ((2 * i, False), (2 * i + 1, True)):
            limits = dvmax if increment else vmax
            for j, (column, side, sub) in enumerate(sides):
                ax = axes[row][j]
                v = values[(name, column, increment)]
                _time_series(
                    ax,
                    {name: log},
                    {name: v},
                    colours,
                    rf"$\Delta v_{{{sub}}}$ per step (m/s)"
                    if increment
                    else rf"$v_{{{sub}}}$ (m/s)",
                )
                for lim in limits:
                    ax.axhline(lim, **_LIMIT_STYLE)
                    ax.axhline(-lim, **_LIMIT_STYLE)
                top = bound(increment, limits)
                ax.set_ylim(-top, top)
                what = "increment" if increment else "command"
                _panel(ax, next(letters), f"{variant_label(name)}, {side} track: {what}")
                if increment:
                    ax.annotate(
                        f"mean |Δv| {np.nanmean(np.abs(v)):.4f} m/s",
                        xy=(0.99, 0.97),
                        xycoords="axes fraction",
                        ha="right",
                        va="top",
                        fontsize=7.5,
                        color=colours[name],
                    )
                if row < 2 * n - 1:
                    ax.set_xlabel("")
    handles, labels = _run_handles(logs, colours, reference=False)
    limit_text = (
        ", ".join(f"±{v:g}" for v in vmax)
        + " m/s; Δ "
        + ", ".join(f"±{v:g}" for v in dvmax)
        + " m/s"
    )
    handles.append(Line2D([], [], **_LIMIT_STYLE))
    labels.append(f"Limits ({limit_text})")
    _figure_legend(fig, handles, labels)
    fig.suptitle(
        title
        or f"{_scenario_name(logs)}{_payload_text(logs)}: track speed commands (Fig. 8 analogue)",
        fontsize=12,
    )
    return fig


# ------------------------------------------------------------------------------- Figs. 9-11


def field_figure(
    logs: Mapping[str, RunLog], reference: Reference, title: str | None = None
) -> Figure:
    """Figs. 9-11 analogue: a field run's tracking and its deviations.

    (a) XY tracking, (b) lateral and (c) longitudinal deviation (cm; the position error at the
    same time in the reference frame, + left / + ahead) and (d) heading deviation (rad), against
    time.  ``title`` defaults to the scenario name and payload.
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
            ("Lateral deviation (+ left)", "Lateral deviation (cm)", "lateral_m", 100.0, "b"),
            (
                "Longitudinal deviation (+ ahead)",
                "Longitudinal deviation (cm)",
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


# ------------------------------------------------------------------------------- file writers


def plot_reference(
    setup: Any,
    path: str | Path,
    *,
    fmt: str | None = None,
    dpi: float = DEFAULT_DPI,
    title: str | None = None,
    grid_points: int = 70,
) -> Path:
    """Write the Fig. 6 analogue of a built scenario (:func:`reference_figure`) to ``path``."""
    out, fmt = _resolve_path(path, fmt)
    return _save(reference_figure(setup, title=title, grid_points=grid_points), out, fmt, dpi)


def plot_tracking(
    logs: Mapping[str, RunLog],
    reference: Reference,
    path: str | Path,
    *,
    fmt: str | None = None,
    dpi: float = DEFAULT_DPI,
    title: str | None = None,
    zoom: bool = True,
) -> Path:
    """Write the Fig. 7 analogue (:func:`tracking_figure`) to ``path``."""
    out, fmt = _resolve_path(path, fmt)
    return _save(tracking_figure(logs, reference, title=title, zoom=zoom), out, fmt, dpi)


def plot_commands(
    logs: Mapping[str, RunLog],
    path: str | Path,
    *,
    fmt: str | None = None,
    dpi: float = DEFAULT_DPI,
    title: str | None = None,
) -> Path:
    """Write the Fig. 8 analogue (:func:`commands_figure`) to ``path``."""
    out, fmt = _resolve_path(path, fmt)
    return _save(commands_figure(logs, title=title), out, fmt, dpi)


def plot_field(
    logs: Mapping[str, RunLog],
    reference: Reference,
    path: str | Path,
    title: str | None = None,
    *,
    fmt: str | None = None,
    dpi: float = DEFAULT_DPI,
) -> Path:
    """Write the Figs. 9-11 analogue (:func:`field_figure`) to ``path``."""
    out, fmt = _resolve_path(path, fmt)
    return _save(field_figure(logs, reference, title), out, fmt, dpi)
