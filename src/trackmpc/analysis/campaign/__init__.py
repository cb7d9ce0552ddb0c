"""Monte-Carlo campaigns: many independent closed-loop runs, a tidy results table, statistics.

A campaign spec (:mod:`~trackmpc.analysis.campaign.spec`) names scenarios, a grid over scenario
fields, controller variants and a number of noise seeds; :func:`expand` turns it into the runs
``scenario x grid point x seed x variant``, each an independent :class:`RunTask` with a stable
``run_id``, executed in-process, in local worker processes or on a Dask cluster.  The same spec
gives the same table, row for row, whatever the backend (the wall-clock columns of
:data:`TIMING_COLUMNS` excepted).  Typical use::

    spec = load_campaign("paper-question")        # or a YAML path, or a mapping
    df = run_campaign(spec, "out", workers=2)     # one row per run; resume=True continues
    campaign_report("out")                        # out/report.md, summary.csv, figures/

One concept per module (``spec``, ``expansion``, ``store``, ``executors``, ``runner``, ``stats``,
``report``); every public name is importable from here.  Errors are
:class:`trackmpc.errors.CampaignError` (a ``ValueError``), naming what was wrong and what is
allowed.  The figures are drawn by :mod:`trackmpc.plots.campaign`; importing this package does
not import matplotlib.
"""

from trackmpc.analysis.campaign.executors import dask_client, execute, run_task
from trackmpc.analysis.campaign.expansion import RunTask, derive_seed, expand
from trackmpc.analysis.campaign.report import campaign_report
from trackmpc.analysis.campaign.runner import run_campaign
from trackmpc.analysis.campaign.spec import (
    CampaignSpec,
    SeedsSpec,
    builtin_campaigns,
    load_campaign,
)
from trackmpc.analysis.campaign.stats import DEFAULT_INDICATORS, summarise
from trackmpc.analysis.campaign.store import (
    COUNT_COLUMNS,
    METRIC_COLUMNS,
    TIMING_COLUMNS,
    grid_columns,
    load_results,
)
from trackmpc.errors import CampaignError

__all__ = [
    "COUNT_COLUMNS",
    "DEFAULT_INDICATORS",
    "METRIC_COLUMNS",
    "TIMING_COLUMNS",
    "CampaignError",
    "CampaignSpec",
    "RunTask",
    "SeedsSpec",
    "builtin_campaigns",
    "campaign_report",
    "dask_client",
    "derive_seed",
    "execute",
    "expand",
    "grid_columns",
    "load_campaign",
    "load_results",
    "run_campaign",
    "run_task",
    "summarise",
]
