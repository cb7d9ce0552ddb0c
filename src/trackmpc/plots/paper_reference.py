"""Fig. 6 of the paper: the reference trajectory of a built scenario over its terrain.

:func:`reference_figure` draws (a) the 3-D reference on the terrain surface, (b) its XY
projection over terrain-height contours and (c) the reference's roll and pitch preview against
time with the arc length on a secondary axis.  The file writer is in :mod:`trackmpc.plots.paper`.

Frames and units: world XY in m (the terrain's and the reference's frame), terrain height Z in m
(vertical scale exaggerated in (a)), roll γ (+ left side up) and pitch β (+ nose down) in deg,
time in s, arc length in m.
"""

from __future__ import annotations

from typing import Any, cast

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.collections import QuadMesh
from matplotlib.figure import Figure
from matplotlib.ticker import MaxNLocator

from trackmpc.plots.common import (
    _END_COLOUR,
    _LINE_WIDTH,
    _START_COLOUR,
    _WIDTH_IN,
    DEFAULT_DPI,
    _legend,
    _xy_axes,
)
from trackmpc.reference import Reference

__all__ = ["reference_figure"]


def reference_figure(setup: Any, *, title: str | None = None, grid_points: int = 70) -> Figure:
    """Fig. 6 analogue: the reference of a built scenario over its terrain.

    (a) 3-D reference on the terrain surface (height sampled on a ``grid_points`` square grid
    around the path; vertical scale exaggerated), (b) XY projection over terrain-height contours
    with start and end markers, (c) the reference's roll and pitch preview (deg) against time,
    with the arc length on the top axis.

    Parameters
    ----------
    setup : trackmpc.scenario.spec.SimulationSetup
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
