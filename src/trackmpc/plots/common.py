"""What every figure of :mod:`trackmpc.plots` shares: colours, labels, file writing, helpers.

- Colours and labels: each controller variant has one colour in every figure
  (:func:`variant_color`; colour-blind-safe Okabe-Ito colours) and one legend label
  (:func:`variant_label`); the reference is always black dashed (:data:`REFERENCE_STYLE`).
- Files: :func:`save_figure` renders a figure in memory and writes it with
  :func:`trackmpc.io.files.atomic_write_bytes` (PNG or SVG, :data:`ALLOWED_FORMATS`), so an
  interrupted call never leaves a truncated figure.
- Helpers: the panels, axes, time series and legends the figure modules draw with.

Figures use :class:`matplotlib.figure.Figure` with an Agg canvas directly: no pyplot, no global
backend or rcParams changes, nothing shown or printed.
"""

from __future__ import annotations

import io
import logging
import math
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any, Literal

import numpy as np
from matplotlib.axes import Axes
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.lines import Line2D

from trackmpc.io.files import atomic_write_bytes
from trackmpc.io.runlog import RunLog
from trackmpc.reference import Reference
from trackmpc.sim.metrics import deviations

__all__ = [
    "ALLOWED_FORMATS",
    "DEFAULT_DPI",
    "REFERENCE_STYLE",
    "VARIANT_COLORS",
    "VARIANT_LINESTYLES",
    "save_figure",
    "variant_color",
    "variant_linestyle",
    "variant_label",
]

_LOG = logging.getLogger(__name__)

#: Figure file formats the functions write.
ALLOWED_FORMATS: tuple[str, ...] = ("png", "svg")
#: Resolution of PNG files (dots per inch).
DEFAULT_DPI = 150

#: Fixed colours of the built-in controllers (Okabe-Ito, then Paul Tol's muted colours: both
#: colour-blind safe); no two are shades of one hue (the recommended preset is black).
VARIANT_COLORS: dict[str, str] = {
    "conventional": "#D55E00",  # vermilion
    "improved": "#0072B2",  # blue
    "adaptive": "#000000",  # black
    "improved-paper-lm": "#009E73",  # bluish green
    "improved-plus": "#CC79A7",  # reddish purple
    "feedforward-only": "#E69F00",  # orange
    "pure-pursuit": "#882255",  # wine
    "stanley": "#999933",  # olive
    "kanayama": "#DDCC77",  # sand
    "mppi": "#661100",  # brown
}
#: Line styles of the built-in controllers: a second cue besides the colour (grey-scale print,
#: colour vision), distinct for the controllers drawn together.
VARIANT_LINESTYLES: dict[str, Any] = {
    "conventional": "-",
    "improved": "--",
    "adaptive": "-",
    "improved-paper-lm": ":",
    "improved-plus": "-.",
    "feedforward-only": (0, (3, 1, 1, 1, 1, 1)),
    "pure-pursuit": (0, (5, 1)),
    "stanley": (0, (1, 1)),
    "kanayama": (0, (3, 1, 1, 1)),
    "mppi": (0, (5, 2, 1, 2)),
}
#: Line styles handed out, in order, to variants not in :data:`VARIANT_LINESTYLES`.
_EXTRA_LINESTYLES: tuple[Any, ...] = ("-", "--", "-.", ":", (0, (5, 1)), (0, (1, 1)))
#: Colours handed out, in order, to variants not in :data:`VARIANT_COLORS` (none of those).
_EXTRA_COLORS = (
    "#56B4E9",
    "#117733",
    "#44AA99",
    "#AA4499",
    "#332288",
    "#6699CC",
    "#888888",
    "#F0E442",
    "#BBBBBB",
    "#EE7733",
)
_LABELS = {"conventional": "Conventional NMPC", "improved": "Improved NMPC"}

#: Line style of the reference in every figure.
REFERENCE_STYLE: dict[str, Any] = {
    "color": "black",
    "linestyle": "--",
    "linewidth": 1.3,
    "label": "Reference",
}
_LIMIT_STYLE: dict[str, Any] = {"color": "0.35", "linestyle": ":", "linewidth": 1.3}
_LINE_WIDTH = 1.4
_START_COLOUR = "#009E73"
_END_COLOUR = "#D55E00"
_WIDTH_IN = 9.0  # figure width (in): 1350 px at 150 dpi, legible when scaled to ~800 px
#: A horizontal path whose extents differ by more than this ratio is drawn with unequal axes.
_MAX_EQUAL_ASPECT_RATIO = 4.0


# ------------------------------------------------------------------------------- colours, labels


def variant_color(name: str, taken: Iterable[str] = ()) -> str:
    """Colour of controller variant ``name``.

    The built-in presets have fixed colours (:data:`VARIANT_COLORS`); another name gets the first
    colour of a spare palette not in ``taken`` (deterministic; colours repeat only after ten
    unknown variants in one figure).
    """
    if name in VARIANT_COLORS:
        return VARIANT_COLORS[name]
    used = set(taken)
    for colour in _EXTRA_COLORS:
        if colour not in used:
            return colour
    return _EXTRA_COLORS[sum(map(ord, name)) % len(_EXTRA_COLORS)]


def variant_label(name: str) -> str:
    """Legend label of a variant ("Conventional NMPC", "Improved NMPC", else the name)."""
    return _LABELS.get(name, name)


def variant_linestyle(name: str, index: int = 0) -> Any:
    """Line style of a variant: fixed for the built-in controllers, else the ``index``-th of a
    spare cycle."""
    if name in VARIANT_LINESTYLES:
        return VARIANT_LINESTYLES[name]
    return _EXTRA_LINESTYLES[index % len(_EXTRA_LINESTYLES)]


def _linestyles(names: Sequence[str]) -> dict[str, Any]:
    return {n: variant_linestyle(n, i) for i, n in enumerate(names)}


def _colours(names: Sequence[str]) -> dict[str, str]:
    out: dict[str, str] = {n: VARIANT_COLORS[n] for n in names if n in VARIANT_COLORS}
    for n in names:
        if n not in out:
            out[n] = variant_color(n, out.values())
    return out


# ------------------------------------------------------------------------------- files


def _resolve_path(path: str | Path, fmt: str | None) -> tuple[Path, str]:
    """The file to write and its format, from ``fmt`` or the path's suffix."""
    path = Path(path)
    suffix = path.suffix.lower().lstrip(".")
    allowed = " or ".join(ALLOWED_FORMATS)
    if fmt is not None:
        fmt_l = str(fmt).lower().lstrip(".")
        if fmt_l not in ALLOWED_FORMATS:
            raise ValueError(f"figure format {fmt!r} is not allowed: choose {allowed}")
        if suffix in ALLOWED_FORMATS and suffix != fmt_l:
            raise ValueError(
                f"figure path {str(path)!r} ends in .{suffix} but fmt={fmt!r}: "
                f"give a matching suffix ({allowed}) or no suffix"
            )
        if suffix != fmt_l:
            path = path.with_name(path.name + f".{fmt_l}")
        return path, fmt_l
    if not suffix:
        return path.with_name(path.name + ".png"), "png"
    if suffix not in ALLOWED_FORMATS:
        raise ValueError(
            f"figure format {suffix!r} (from {str(path)!r}) is not allowed: choose {allowed}"
        )
    return path, suffix


def _new_figure(height_in: float, width_in: float = _WIDTH_IN) -> Figure:
    fig = Figure(figsize=(width_in, height_in), dpi=DEFAULT_DPI, layout="constrained")
    FigureCanvasAgg(fig)
    return fig


def _save(fig: Figure, path: Path, fmt: str, dpi: float) -> Path:
    buffer = io.BytesIO()
    metadata = {"Date": None} if fmt == "svg" else None  # reproducible SVG files
    fig.savefig(buffer, format=fmt, dpi=dpi, metadata=metadata)
    atomic_write_bytes(path, buffer.getvalue())
    _LOG.debug("wrote figure %s", path)
    return path


def save_figure(
    fig: Figure, path: str | Path, *, fmt: str | None = None, dpi: float = DEFAULT_DPI
) -> Path:
    """Render ``fig`` in memory and write it atomically; returns the path written.

    The format is ``fmt`` or the path's suffix (``.png`` or ``.svg``; none means PNG and the
    suffix is added).  Any other format raises :class:`ValueError` naming the allowed ones.
    """
    out, fmt = _resolve_path(path, fmt)
    return _save(fig, out, fmt, dpi)


# ------------------------------------------------------------------------------- helpers


def _check_logs(logs: Mapping[str, RunLog]) -> dict[str, RunLog]:
    if not isinstance(logs, Mapping) or not logs:
        raise ValueError("logs must be a non-empty mapping of variant name -> RunLog")
    for name, log in logs.items():
        if not isinstance(log, RunLog):
            raise TypeError(f"logs[{name!r}] is a {type(log).__name__}, not a RunLog")
    return dict(logs)


def _scenario_name(logs: Mapping[str, RunLog]) -> str:
    names = []
    for log in logs.values():
        name = str(log.metadata.get("scenario", "")).strip()
        if name and name not in names:
            names.append(name)
    return " / ".join(names) if names else "unnamed scenario"


def _payload_text(logs: Mapping[str, RunLog]) -> str:
    masses: set[Any] = {log.metadata.get("payload_kg") for log in logs.values()}
    masses.discard(None)
    if len(masses) != 1:
        return ""
    mass = float(masses.pop())
    return ", no load" if mass == 0 else f", {mass:g} kg payload"


def _run_label(name: str, log: RunLog) -> str:
    label = variant_label(name)
    if log.end_reason not in ("completed", "unknown"):
        label += f" (ended at {log['t_s'][-1]:.0f} s)"
    return label


def _panel(ax: Axes, letter: str, title: str) -> None:
    ax.set_title(f"({letter}) {title}", loc="left", fontsize=10.5)
    ax.grid(True, linewidth=0.5, alpha=0.4)


def _xy_axes(ax: Axes, xy: np.ndarray, adjustable: Literal["box", "datalim"] = "datalim") -> None:
    """Equal axes for a compact path; unequal (and said so) for a long thin one."""
    span = np.ptp(xy, axis=0) if len(xy) else np.zeros(2)
    lo, hi = float(np.min(span)), float(np.max(span))
    ax.set_xlabel("X (m)")
    if hi > 0 and lo * _MAX_EQUAL_ASPECT_RATIO >= hi:
        ax.set_aspect("equal", adjustable=adjustable)
        ax.set_ylabel("Y (m)")
    else:
        ax.set_ylabel("Y (m, not to scale)")


def _start_marker(ax: Axes, reference: Reference) -> None:
    """A black dot at the start of the reference, labelled on its right-hand side."""
    x0, y0 = reference.points[0]
    c, s = math.cos(reference.theta_rad[0]), math.sin(reference.theta_rad[0])
    ox, oy = 7 * s, -7 * c  # right of the initial heading, clear of the path
    ax.plot(x0, y0, marker="o", color="black", markersize=6, linestyle="none", zorder=4)
    ax.annotate(
        "start",
        xy=(x0, y0),
        xytext=(ox, oy),
        textcoords="offset points",
        ha="left" if ox > 3 else "right" if ox < -3 else "left",
        va="bottom" if oy > 3 else "top" if oy < -3 else "center",
        fontsize=8,
    )


def _draw_xy(
    ax: Axes, logs: Mapping[str, RunLog], reference: Reference, colours: Mapping[str, str]
) -> None:
    pts = reference.points
    ax.plot(pts[:, 0], pts[:, 1], **REFERENCE_STYLE, zorder=3)
    _start_marker(ax, reference)
    everything = [pts]
    styles = _linestyles(list(logs))
    for name, log in logs.items():
        x, y = log["true_x_m"], log["true_y_m"]
        ax.plot(
            x,
            y,
            color=colours[name],
            linestyle=styles[name],
            linewidth=_LINE_WIDTH,
            label=_run_label(name, log),
            zorder=2,
        )
        if log.end_reason not in ("completed", "unknown"):
            ax.plot(x[-1], y[-1], marker="x", color=colours[name], markersize=8)
        everything.append(np.column_stack([x, y]))
    xy = np.vstack(everything)
    _xy_axes(ax, xy[np.all(np.isfinite(xy), axis=1)])


def _line_width(logs: Mapping[str, RunLog]) -> float:
    """Thinner lines for long runs, so that overlapping variants stay distinguishable."""
    n = max(len(log) for log in logs.values())
    return _LINE_WIDTH if n <= 400 else 1.0


def _time_series(
    ax: Axes,
    logs: Mapping[str, RunLog],
    values: Mapping[str, np.ndarray],
    colours: Mapping[str, str],
    ylabel: str,
    *,
    zero_line: bool = True,
) -> None:
    width = _line_width(logs)
    styles = _linestyles(list(logs))
    for name, log in logs.items():
        ax.plot(
            log["t_s"],
            values[name],
            color=colours[name],
            linestyle=styles[name],
            linewidth=width,
            label=_run_label(name, log),
        )
    if zero_line:
        ax.axhline(0.0, color="0.6", linewidth=0.8, zorder=0)
    ax.set_xlabel("Time (s)")
    ax.set_ylabel(ylabel)
    ax.set_xlim(_time_limits(logs))


def _xy_and_deviation_panels(
    fig: Figure,
    logs: Mapping[str, RunLog],
    reference: Reference,
    colours: Mapping[str, str],
    xy_title: str,
    panels: Sequence[tuple[str, str, str, float, str]],
) -> Any:
    """(a) the XY paths and one time-series panel per entry of ``panels`` on a 2 x 2 grid
    (filled row by row): ``(title, ylabel, Deviations attribute, scale, letter)``.  Returns the
    grid (a cell left free takes another panel)."""
    grid = fig.add_gridspec(2, 2)
    ax_xy = fig.add_subplot(grid[0, 0])
    _draw_xy(ax_xy, logs, reference, colours)
    _panel(ax_xy, "a", xy_title)
    dev = _deviations(logs, reference)
    for cell, (title, ylabel, attribute, scale, letter) in zip(
        (grid[0, 1], grid[1, 0], grid[1, 1]), panels
    ):
        ax = fig.add_subplot(cell)
        _time_series(
            ax, logs, {n: scale * getattr(d, attribute) for n, d in dev.items()}, colours, ylabel
        )
        _panel(ax, letter, title)
    return grid


def _time_limits(logs: Mapping[str, RunLog]) -> tuple[float, float]:
    t0 = min(float(log["t_s"][0]) for log in logs.values())
    t1 = max(float(log["t_s"][-1]) for log in logs.values())
    return (t0, t1) if t1 > t0 else (t0 - 0.5, t0 + 0.5)


def _deviations(logs: Mapping[str, RunLog], reference: Reference) -> dict[str, Any]:
    return {name: deviations(log, reference) for name, log in logs.items()}


def _deadline_ms(logs: Mapping[str, RunLog]) -> float:
    """The step deadline (ms): the controller's ``deadline_s`` if set, else the period."""
    for log in logs.values():
        meta = log.metadata
        spec = meta.get("spec") or {}
        deadline = (
            (spec.get("controller") or {}).get("deadline_s") if isinstance(spec, dict) else None
        )
        if deadline is not None:
            return 1e3 * float(deadline)
        if meta.get("period_s") is not None:
            return 1e3 * float(meta["period_s"])
    return 100.0


def _limit_values(logs: Mapping[str, RunLog], key: str, default: float) -> list[float]:
    raw = (log.metadata.get(key) for log in logs.values())
    values = sorted({float(default if v is None else v) for v in raw})
    return [v for v in values if math.isfinite(v)]


def _legend(ax: Axes, **kwargs: Any) -> None:
    kwargs.setdefault("fontsize", 8.5)
    kwargs.setdefault("framealpha", 0.85)
    ax.legend(**kwargs)


def _figure_legend(fig: Figure, handles: list[Any], labels: list[str]) -> None:
    fig.legend(
        handles,
        labels,
        loc="outside lower center",
        ncol=min(len(labels), 5),
        fontsize=9,
        frameon=False,
    )


def _run_handles(
    logs: Mapping[str, RunLog], colours: Mapping[str, str], reference: bool
) -> tuple[list[Any], list[str]]:
    handles: list[Any] = []
    labels: list[str] = []
    if reference:
        style = {k: v for k, v in REFERENCE_STYLE.items() if k != "label"}
        handles.append(Line2D([], [], **style))
        labels.append(REFERENCE_STYLE["label"])
    styles = _linestyles(list(logs))
    for name, log in logs.items():
        handles.append(
            Line2D([], [], color=colours[name], linestyle=styles[name], linewidth=_LINE_WIDTH)
        )
        labels.append(_run_label(name, log))
    return handles, labels
