"""Every figure trackmpc draws: the paper's (Figs. 6-11) from scenarios and run logs, the payload
summary, the campaign distributions and the fault study.

Each ``plot_*`` function draws one figure, writes it to ``path`` and returns the
:class:`~pathlib.Path` written.  Format: PNG (``dpi`` 150) unless the path ends in ``.svg`` or
``fmt="svg"`` is given; a path without a suffix gets ``.png`` (or ``.svg``); any other format
raises :class:`ValueError`.  Files are rendered into memory first and then written with
:func:`trackmpc.io.files.atomic_write_bytes`, so an interrupted call never leaves a truncated
figure.
Each has a ``*_figure`` twin that returns the :class:`matplotlib.figure.Figure` instead (for
notebooks, or to adjust before :func:`save_figure`).

The figures use :class:`matplotlib.figure.Figure` with an Agg canvas directly: no pyplot, no
global backend or rcParams changes, nothing shown or printed.

============================  ======================================================================
writer / builder              figure
============================  ======================================================================
``plot_reference``            Fig. 6: (a) 3-D reference over the terrain, (b) XY projection,
``reference_figure``          (c) roll and pitch along the path
``plot_tracking``             Fig. 7: (a) XY tracking (+ zoom on the largest deviation),
``tracking_figure``           (b) tracking deviation, (c) heading, (d) heading deviation,
                              (e) optimisation solve time with the deadline
``plot_commands``             Fig. 8: left/right track speed commands and their per-step
``commands_figure``           increments with the amplitude and increment limits, one row
                              pair per variant (small multiples: no variant hides another)
``plot_field``                Figs. 9-11: (a) XY tracking, (b) lateral, (c) longitudinal and
``field_figure``              (d) heading deviation
``plot_run``                  a user's runs of one scenario: (a) XY paths, (b) lateral and
``run_figure``                (c) heading deviation, (d) track speed commands with the limits
                              (``trackmpc simulate --plot``, ``compare --plot``)
``plot_payload_summary``      grouped bars of (mean) deviations per payload and variant
``payload_summary_figure``
``campaign_distribution_png`` a campaign report's box + strip plots (PNG bytes)
``plot_fault_study``          the fault study: deviation with and without each fault
``plot_deviation_definitions`` what tracking, lateral and longitudinal deviation measure, on
``deviation_definitions_figure`` one drawn pose (the README's figure)
============================  ======================================================================

Units follow the paper: positions in m, position deviations in cm, heading in deg and heading
deviation in rad, solve time in ms.  Deviations are :func:`trackmpc.sim.metrics.deviations`
(signed).
Each controller variant has one colour in every figure (:func:`variant_color`; colour-blind-safe
Okabe-Ito colours); the reference is always black dashed.

Modules: ``common`` (colours, labels, files, shared drawing helpers), ``paper`` (the writers of
Figs. 6-11), ``paper_reference`` (Fig. 6), ``paper_tracking`` (Figs. 7 and 9-11),
``paper_commands`` (Fig. 8), ``runs`` (the figure of a user's runs), ``payload`` (the payload
summary), ``campaign``, ``reliability`` and ``budget`` (the figures of
:mod:`trackmpc.analysis.campaign`,
:mod:`trackmpc.analysis.reliability` and :mod:`trackmpc.analysis.budget`, which import them only
when drawing).
Importing this package imports matplotlib.
"""

from trackmpc.plots.campaign import campaign_distribution_png
from trackmpc.plots.common import (
    ALLOWED_FORMATS,
    DEFAULT_DPI,
    REFERENCE_STYLE,
    VARIANT_COLORS,
    VARIANT_LINESTYLES,
    save_figure,
    variant_color,
    variant_label,
    variant_linestyle,
)
from trackmpc.plots.explain import deviation_definitions_figure, plot_deviation_definitions
from trackmpc.plots.paper import plot_commands, plot_field, plot_reference, plot_tracking
from trackmpc.plots.paper_commands import commands_figure
from trackmpc.plots.paper_reference import reference_figure
from trackmpc.plots.paper_tracking import field_figure, tracking_figure
from trackmpc.plots.payload import payload_summary_figure, plot_payload_summary
from trackmpc.plots.reliability import plot_fault_study
from trackmpc.plots.runs import plot_run, run_figure

__all__ = [
    "deviation_definitions_figure",
    "plot_deviation_definitions",
    "ALLOWED_FORMATS",
    "DEFAULT_DPI",
    "REFERENCE_STYLE",
    "VARIANT_COLORS",
    "VARIANT_LINESTYLES",
    "campaign_distribution_png",
    "commands_figure",
    "field_figure",
    "payload_summary_figure",
    "plot_commands",
    "plot_fault_study",
    "plot_field",
    "plot_payload_summary",
    "plot_reference",
    "plot_run",
    "plot_tracking",
    "reference_figure",
    "run_figure",
    "save_figure",
    "tracking_figure",
    "variant_color",
    "variant_linestyle",
    "variant_label",
]
