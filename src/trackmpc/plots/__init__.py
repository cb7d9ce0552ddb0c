"""Every figure trackmpc draws: the paper's Figs. 6-11, a user's runs, the payload summary, the
campaign distributions and the fault study.

Each ``plot_*`` function draws one figure, writes it to ``path`` (PNG at ``dpi`` 150, or SVG for a
``.svg`` path or ``fmt="svg"``) and returns the :class:`~pathlib.Path` written; its ``*_figure``
twin returns the :class:`matplotlib.figure.Figure` instead (for notebooks, or to adjust before
:func:`save_figure`).  No pyplot is used: no global state changes, nothing is shown.

Figures: :func:`plot_reference` (Fig. 6), :func:`plot_tracking` (Fig. 7), :func:`plot_commands`
(Fig. 8), :func:`plot_field` (Figs. 9-11), :func:`plot_run` (a user's runs of one scenario),
:func:`plot_payload_summary`, :func:`campaign_distribution_png`, :func:`plot_fault_study` and
:func:`plot_deviation_definitions` (what each deviation measures).

Units follow the paper: positions in m, position deviations in cm, heading in deg, heading
deviation in rad, solve time in ms; deviations are :func:`trackmpc.sim.metrics.deviations`
(signed).  Each controller variant has one colour in every figure (:func:`variant_color`,
Okabe-Ito); the reference is always black dashed.  Importing this package imports matplotlib.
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
