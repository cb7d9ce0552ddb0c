"""The figures of the paper (Figs. 6-11) from a built scenario and run logs: the file writers.

Fig. 6 (:func:`reference_figure`): the reference over its terrain; Fig. 7
(:func:`tracking_figure`): tracking by several variants, with the solve times; Fig. 8
(:func:`commands_figure`): track speed commands and increments with the limits; Figs. 9-11
(:func:`field_figure`): a field run's lateral, longitudinal and heading deviations.  Each has a
``plot_*`` writer here; the panels are listed in :mod:`trackmpc.plots`.  The figures are drawn in
:mod:`trackmpc.plots.paper_reference` (Fig. 6), :mod:`trackmpc.plots.paper_tracking` (Figs. 7 and
9-11) and :mod:`trackmpc.plots.paper_commands` (Fig. 8); their builders are re-exported here.

Units follow the paper: positions in m, position deviations in cm, heading in deg and heading
deviation in rad, solve time in ms.  Deviations are :func:`trackmpc.sim.metrics.deviations`
(signed).
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

from trackmpc.analysis.experiments.comparison import Comparison
from trackmpc.io.runlog import RunLog
from trackmpc.plots.common import DEFAULT_DPI, _resolve_path, _save
from trackmpc.plots.paper_commands import commands_figure
from trackmpc.plots.paper_reference import reference_figure
from trackmpc.plots.paper_tracking import field_figure, tracking_figure
from trackmpc.reference import Reference

__all__ = [
    "experiment_figure",
    "plot_commands",
    "plot_field",
    "plot_reference",
    "plot_tracking",
]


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


def experiment_figure(figure: str, comp: Comparison, path: str | Path) -> Path:
    """One figure of a reproduced experiment (``trackmpc reproduce``), written to ``path``.

    ``figure`` is its file name: ``fig6_reference.png``, ``fig7_tracking.png`` and
    ``fig8_commands.png`` of the simulation experiment, ``fig9..11_<scenario>.png`` (Figs. 9-11)
    of a field experiment.  The paper's figures compare its two controllers; the recommended
    one is drawn beside them (every controller's numbers are in the tables; seven in one figure
    are unreadable).
    """
    paper_and_ours: tuple[str, ...] = ("conventional", "improved", "adaptive")
    shown = [v for v in paper_and_ours if v in comp.results] or list(comp.results)
    logs = {v: comp.results[v].log for v in shown}
    ref = comp.setup.reference
    if figure == "fig6_reference.png":
        return plot_reference(comp.setup, path)
    if figure == "fig7_tracking.png":
        return plot_tracking(logs, ref, path)
    if figure == "fig8_commands.png":
        return plot_commands(logs, path)
    return plot_field(logs, ref, path)
