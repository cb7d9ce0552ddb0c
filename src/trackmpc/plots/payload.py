"""The payload summary: grouped bars of deviations per payload and controller variant (the
numbers of paper Tables 4-6 as a figure)."""

from __future__ import annotations

import math
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.figure import Figure
from matplotlib.lines import Line2D

from trackmpc.plots.common import (
    DEFAULT_DPI,
    _colours,
    _figure_legend,
    _new_figure,
    _resolve_path,
    _save,
    variant_label,
)

__all__ = ["payload_summary_figure", "plot_payload_summary"]

_INDICATORS = {
    "lateral_cm": ("Lateral deviation", "cm"),
    "longitudinal_cm": ("Longitudinal deviation", "cm"),
    "heading_rad": ("Heading deviation", "rad"),
}
_UNITS = {"cm": "cm", "m": "m", "rad": "rad", "deg": "deg", "ms": "ms", "s": "s", "mps": "m/s"}


def _indicator_text(key: str) -> tuple[str, str]:
    if key in _INDICATORS:
        return _INDICATORS[key]
    stem, _, unit = key.rpartition("_")
    if stem and unit in _UNITS:
        return stem.replace("_", " ").capitalize(), _UNITS[unit]
    return key.replace("_", " ").capitalize(), ""


def payload_summary_figure(
    table: Mapping[str, Mapping[str, Mapping[str, float]]],
    *,
    title: str | None = None,
    statistic: str = "Mean",
) -> Figure:
    """Grouped bar chart of deviations per payload and controller variant.

    ``table[payload_label][variant][indicator]`` holds one number; the indicators are
    ``lateral_cm``, ``longitudinal_cm`` and ``heading_rad`` (paper Tables 4-6; others ending in a
    unit such as ``_cm`` or ``_ms`` get a panel too).  One panel per indicator, one group per
    payload, one bar per variant; bars of other variants are labelled with their change relative
    to ``conventional`` when that is present.  Missing or non-finite values leave a gap.
    ``statistic`` names what the numbers are (for the axis labels).
    """
    if not isinstance(table, Mapping) or not table:
        raise ValueError(
            "table must be a non-empty mapping: payload label -> variant -> {indicator: value}"
        )
    payloads = [str(p) for p in table]
    variants: list[str] = []
    keys: list[str] = []
    for per_variant in table.values():
        if not isinstance(per_variant, Mapping):
            raise TypeError("table values must map variant -> {indicator: value}")
        for variant, values in per_variant.items():
            if variant not in variants:
                variants.append(variant)
            for key in values:
                if key not in keys:
                    keys.append(key)
    if not keys:
        raise ValueError("table holds no indicator values")
    keys = [k for k in _INDICATORS if k in keys] + [k for k in keys if k not in _INDICATORS]
    colours = _colours(variants)

    def value(payload: Any, variant: str, key: str) -> float:
        try:
            v = float(table[payload][variant][key])
        except (KeyError, TypeError, ValueError):
            return math.nan
        return v if math.isfinite(v) else math.nan

    n_panels = len(keys)
    cols = min(n_panels, 3)
    rows = math.ceil(n_panels / cols)
    fig = _new_figure(3.4 * rows + 0.9)
    axes = np.atleast_1d(fig.subplots(rows, cols, squeeze=False).ravel())
    width = 0.8 / len(variants)
    centres = np.arange(len(payloads))
    for i, (ax, key) in enumerate(zip(axes, keys, strict=False)):
        name, unit = _indicator_text(key)
        top = 0.0
        for j, variant in enumerate(variants):
            heights = np.array([value(p, variant, key) for p in table])
            xs = centres + (j - (len(variants) - 1) / 2) * width
            ax.bar(
                xs,
                heights,
                width=width * 0.95,
                color=colours[variant],
                label=variant_label(variant),
            )
            if np.any(np.isfinite(heights)):
                top = max(top, float(np.nanmax(heights)))
            if variant == "conventional" or "conventional" not in variants:
                continue
            for x, h, p in zip(xs, heights, table, strict=True):
                base = value(p, "conventional", key)
                if math.isfinite(h) and math.isfinite(base) and base > 0:
                    change = 100 * (h - base) / base
                    ax.annotate(
                        f"{change:+.0f}%".replace("-", "\u2212"),
                        xy=(x, h),
                        xytext=(0, 2),
                        textcoords="offset points",
                        ha="center",
                        va="bottom",
                        fontsize=7.5,
                        color=colours[variant],
                    )
        ax.set_xticks(centres, payloads)
        ax.set_ylabel(f"{statistic} {name.lower()}" + (f" ({unit})" if unit else ""))
        ax.set_ylim(0, top * 1.18 if top > 0 else 1.0)
        ax.grid(True, axis="y", linewidth=0.5, alpha=0.4)
        ax.set_title(f"({chr(ord('a') + i)}) {name}", loc="left", fontsize=10.5)
        ax.set_xlabel("Payload")
    for ax in axes[n_panels:]:
        ax.set_visible(False)
    handles = [Line2D([], [], color=colours[v], linewidth=8) for v in variants]
    _figure_legend(fig, handles, [variant_label(v) for v in variants])
    note = (
        " (labels: change vs. Conventional NMPC)"
        if "conventional" in variants and len(variants) > 1
        else ""
    )
    fig.suptitle(title or f"{statistic} tracking deviations by payload{note}", fontsize=12)
    return fig


def plot_payload_summary(
    table: Mapping[str, Mapping[str, Mapping[str, float]]],
    path: str | Path,
    *,
    fmt: str | None = None,
    dpi: float = DEFAULT_DPI,
    title: str | None = None,
    statistic: str = "Mean",
) -> Path:
    """Write the payload bar chart (:func:`payload_summary_figure`) to ``path``."""
    out, fmt = _resolve_path(path, fmt)
    return _save(payload_summary_figure(table, title=title, statistic=statistic), out, fmt, dpi)
