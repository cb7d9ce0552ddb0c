"""Fig. 8 of the paper: the track speed commands and their per-step increments with the limits.

:func:`commands_figure` draws small multiples, one row pair per variant: the left and right track
speed commands ``v_sl``, ``v_sr`` (m/s) against ``±max_speed_mps``, and their increments per
control step ``Δv_k = v_k - v_(k-1)`` (m/s, from 0 before the first step, as
:mod:`trackmpc.sim.metrics`
counts them) against ``±max_increment_mps`` (both limits from each log's metadata; Table 2
defaults 0.6 and 0.1 m/s); time in s.  The file writer is in :mod:`trackmpc.plots.paper`.
"""

from __future__ import annotations

import itertools
import string
from collections.abc import Iterator, Mapping

import numpy as np
from matplotlib.figure import Figure
from matplotlib.lines import Line2D

from trackmpc.io.runlog import RunLog
from trackmpc.plots.common import (
    _LIMIT_STYLE,
    _check_logs,
    _colours,
    _figure_legend,
    _limit_values,
    _new_figure,
    _panel,
    _payload_text,
    _run_handles,
    _scenario_name,
    _time_series,
    variant_label,
)

__all__ = ["commands_figure"]


def _panel_letters() -> Iterator[str]:
    """a, b, ..., z, then a2, b2, ... (a figure may have more panels than letters)."""
    for i in itertools.count():
        yield string.ascii_lowercase[i % 26] + ("" if i < 26 else str(i // 26 + 1))


def commands_figure(logs: Mapping[str, RunLog], *, title: str | None = None) -> Figure:
    """Fig. 8 analogue: track speed commands and their increments with the limits.

    Small multiples, so that no variant hides another: for each variant (in the order of
    ``logs``) one row with its left and right track speed command (m/s) and ``±max_speed_mps``,
    and one row with its left and right increment per control step ``Δv_k = v_k - v_(k-1)``
    (from 0 before the first step, as :mod:`trackmpc.sim.metrics` counts it) and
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
