"""A figure that explains the deviations of :mod:`trackmpc.sim.metrics` on one vehicle pose.

The vehicle at p lags behind the reference point p_ref(t) of the same time and is off the path:

* tracking deviation: the distance from p to the closest point of the *path* (a lagging vehicle
  on the path has none);
* longitudinal / lateral deviation: ``e = R(theta_ref)^T (p - p_ref)``, the error against the
  reference point of the same time, along and across the reference heading (lag counts);
* heading deviation: ``|wrap(theta - theta_ref)|``.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from trackmpc.plots.common import DEFAULT_DPI, REFERENCE_STYLE, _new_figure, _resolve_path, _save
from trackmpc.reference import Reference

__all__ = ["deviation_definitions_figure", "plot_deviation_definitions"]


def deviation_definitions_figure() -> Figure:
    """The figure of the module docstring (a drawn example, not a run)."""
    ref = Reference.from_waypoints([[0, 0], [2, 0.1], [4, 0.6], [6, 1.6], [7.5, 2.8]], 0.4)
    pts, s = ref.points, ref.s_m
    i_ref = int(np.searchsorted(s, 5.2))  # where the reference point is at time t
    i_lag = int(np.searchsorted(s, 3.4))  # where the vehicle is along the path
    theta_lag = ref.theta_rad[i_lag]
    normal = np.array([-math.sin(theta_lag), math.cos(theta_lag)])
    p = pts[i_lag] + 0.45 * normal  # 1.8 m behind and 0.45 m left of the path
    p_ref, th_ref = pts[i_ref], ref.theta_rad[i_ref]
    closest = pts[int(np.argmin(np.linalg.norm(pts - p, axis=1)))]
    along = np.array([math.cos(th_ref), math.sin(th_ref)])
    across = np.array([-math.sin(th_ref), math.cos(th_ref)])
    e_x, e_y = float(along @ (p - p_ref)), float(across @ (p - p_ref))
    heading = theta_lag + 0.25  # the vehicle's heading

    fig = _new_figure(4.0, 7.0)
    ax = fig.add_subplot(1, 1, 1)
    ax.plot(pts[:, 0], pts[:, 1], **REFERENCE_STYLE)
    ax.plot(*p_ref, "o", color="black")

    def xy(v: np.ndarray) -> tuple[float, float]:
        return float(v[0]), float(v[1])

    ax.annotate("p_ref(t): the reference\nat the same time", xy(p_ref), xy(p_ref + (0.25, -0.75)))
    ax.plot(*p, "s", color="#D55E00")
    ax.annotate("vehicle p(t)", xy(p), xy(p + (-1.45, 0.25)), color="#D55E00")
    ax.arrow(*xy(p), 0.7 * math.cos(heading), 0.7 * math.sin(heading), color="#D55E00", width=0.02)

    def span(a: np.ndarray, b: np.ndarray, colour: str, label: str, at: tuple[float, float],
             style: str = "-") -> None:  # fmt: skip
        arrow = {"arrowstyle": "<->", "color": colour, "ls": style}
        ax.annotate("", xy(b), xy(a), arrowprops=arrow)
        mid = 0.5 * (a + b)
        ax.annotate(label, xy(mid), xy(mid + at), color=colour, fontsize=9)

    span(
        p,
        closest,
        "#0072B2",
        f"tracking\n{100 * np.linalg.norm(p - closest):.0f} cm",
        (-0.9, -0.45),
    )
    corner = p_ref + e_x * along
    span(
        p_ref, corner, "#009E73", f"longitudinal |e_x| {100 * abs(e_x):.0f} cm", (-0.9, 0.45), "--"
    )
    span(corner, p, "#CC79A7", f"lateral |e_y| {100 * abs(e_y):.0f} cm", (0.1, -0.55), "--")
    ax.set_aspect("equal")
    ax.set_xlim(-0.2, 7.8)
    ax.set_ylim(-0.6, 3.0)
    ax.set_xlabel("X (m)")
    ax.set_ylabel("Y (m)")
    ax.set_title(
        "tracking: to the closest point of the path; lateral / longitudinal: to the reference\n"
        "point of the same time, across / along its heading (a vehicle that lags has both)",
        fontsize=9,
    )
    return fig


def plot_deviation_definitions(
    path: str | Path, *, fmt: str | None = None, dpi: float = DEFAULT_DPI
) -> Path:
    """Write :func:`deviation_definitions_figure` to ``path`` (PNG or SVG)."""
    out, fmt = _resolve_path(path, fmt)
    return _save(deviation_definitions_figure(), out, fmt, dpi)
