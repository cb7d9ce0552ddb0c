"""The figure of a user's own runs (``trackmpc simulate --plot``, ``trackmpc compare --plot``).

:func:`run_figure` draws any runs of one scenario -- one controller or several -- on one page:
(a) the XY paths over the reference, (b) the lateral deviation (cm) and (c) the heading
deviation (rad) against time, and (d) the left and right track speed commands (m/s) with the
amplitude limit of each log's metadata (earlier runs drawn wider and underneath the later ones,
so that every run stays visible where they coincide).  Unlike the paper's figures it makes no
assumption about the scenario.  :func:`plot_run` writes it (PNG or SVG, like every ``plot_*``
function).
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure
from matplotlib.lines import Line2D

from trackmpc.io.runlog import RunLog
from trackmpc.plots.common import (
    _LIMIT_STYLE,
    DEFAULT_DPI,
    _check_logs,
    _colours,
    _figure_legend,
    _limit_values,
    _line_width,
    _new_figure,
    _panel,
    _payload_text,
    _resolve_path,
    _run_handles,
    _save,
    _scenario_name,
    _time_limits,
    _xy_and_deviation_panels,
)
from trackmpc.reference import Reference

__all__ = ["plot_run", "run_figure"]

#: Line style of the right track's command in panel (d) (the left track's is solid).
RIGHT_TRACK_STYLE = "--"


def run_figure(
    logs: Mapping[str, RunLog], reference: Reference, *, title: str | None = None
) -> Figure:
    """The runs of one scenario on one page (module docstring).

    Parameters
    ----------
    logs : mapping of name -> RunLog
        The runs (a controller name each); drawn in this order, one colour each.
    reference : Reference
        The reference they tracked (``trackmpc.run(...).setup.reference``).
    title : str, optional
        Default: the scenario's name and payload.
    """
    logs = _check_logs(logs)
    colours = _colours(list(logs))
    fig = _new_figure(8.0)
    grid = _xy_and_deviation_panels(
        fig,
        logs,
        reference,
        colours,
        "Path in the XY plane",
        (
            (
                "Lateral deviation (+ left of the reference)",
                "Lateral deviation (cm)",
                "lateral_m",
                100.0,
                "b",
            ),
            ("Heading deviation", "Heading deviation (rad)", "heading_rad", 1.0, "c"),
        ),
    )
    ax_u = fig.add_subplot(grid[1, 1])
    # earlier runs drawn wider and underneath, so that a later run on top leaves them visible
    width = _line_width(logs)
    for i, (name, log) in enumerate(logs.items()):
        wide = width + 1.6 * (len(logs) - 1 - i)
        for column, style in (("cmd_v_sl_mps", "-"), ("cmd_v_sr_mps", RIGHT_TRACK_STYLE)):
            ax_u.plot(
                log["t_s"],
                np.asarray(log[column], dtype=float),
                color=colours[name],
                linestyle=style,
                linewidth=wide,
                zorder=2 + i,
            )
    ax_u.axhline(0.0, color="0.6", linewidth=0.8, zorder=0)
    ax_u.set_xlabel("Time (s)")
    ax_u.set_ylabel("Track speed command (m/s)")
    ax_u.set_xlim(_time_limits(logs))
    vmax = _limit_values(logs, "max_speed_mps", 0.6)
    for lim in vmax:
        ax_u.axhline(lim, **_LIMIT_STYLE)
        ax_u.axhline(-lim, **_LIMIT_STYLE)
    top = max(
        [
            *vmax,
            *(
                float(np.nanmax(np.abs(log[c])))
                for log in logs.values()
                for c in ("cmd_v_sl_mps", "cmd_v_sr_mps")
            ),
        ]
    )
    ax_u.set_ylim(-1.15 * top, 1.15 * top)
    _panel(ax_u, "d", "Track speed commands (solid left, dashed right)")
    handles, labels = _run_handles(logs, colours, reference=True)
    handles.append(Line2D([], [], **_LIMIT_STYLE))
    labels.append("Speed limit (" + ", ".join(f"±{v:g}" for v in vmax) + " m/s)")
    _figure_legend(fig, handles, labels)
    fig.suptitle(title or f"{_scenario_name(logs)}{_payload_text(logs)}", fontsize=12)
    return fig


def plot_run(
    logs: Mapping[str, RunLog],
    reference: Reference,
    path: str | Path,
    *,
    fmt: str | None = None,
    dpi: float = DEFAULT_DPI,
    title: str | None = None,
) -> Path:
    """Write :func:`run_figure` to ``path`` (PNG or SVG); returns the path written."""
    out, fmt = _resolve_path(path, fmt)
    return _save(run_figure(logs, reference, title=title), out, fmt, dpi)
