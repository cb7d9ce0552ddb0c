"""Monte-Carlo campaigns: many independent closed-loop runs, a tidy results table, statistics.

A *campaign spec* (YAML, validated) names scenarios, a grid over scenario fields, controller
variants and a number of noise seeds; it expands to the Cartesian product

    scenario x grid point x seed x variant

(variant innermost, so the runs of one seed for all variants finish close together and an
interrupted campaign leaves complete pairs).  Every run is an independent :class:`RunTask` with a
stable ``run_id`` (a hash of its inputs), executed in-process, in local worker processes
(``concurrent.futures``) or on a Dask cluster; the same spec gives the same table, row for row,
whatever the backend, the number of workers and the completion order (the timing columns in
:data:`TIMING_COLUMNS` are wall-clock measurements and are the only exception).

Typical use::

    spec = load_campaign("paper-question")        # or a YAML path, or a mapping
    df = run_campaign(spec, "out", workers=2)     # one row per run; resume=True continues
    campaign_report("out")                        # out/report.md, summary.csv, figures/

The package, one concept per module (every public name is importable from here):

==============  ===================================================================================
module          what it holds
==============  ===================================================================================
``spec``        the spec schema (:class:`CampaignSpec`), :func:`load_campaign`, built-in campaigns
``expansion``   spec -> :class:`RunTask` list (:func:`expand`), the seeding (:func:`derive_seed`)
``store``       the output folder, the per-run part files, the results table (:func:`load_results`)
``executors``   one run (:func:`run_task`); local worker processes; Dask
``runner``      :func:`run_campaign`: resume, overwrite, interruption, consolidation
``stats``       bootstrap intervals and paired Wilcoxon tests (:func:`summarise`)
``report``      ``report.md``, ``summary.csv`` and the figures (:func:`campaign_report`)
==============  ===================================================================================

Errors are :class:`trackmpc.errors.CampaignError` (a ``ValueError``), naming what was wrong and
what is allowed.  The figures are drawn by :mod:`trackmpc.plots.campaign`; importing this package
does not import matplotlib.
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
