"""Reliability: the controller under faults, and for a long time.

============  =====================================================================================
module        what it holds
============  =====================================================================================
``inject``    controller-side fault injection: :class:`ControllerFault`,
              :class:`FaultInjectingController` (failing OCP, diverging estimator, non-finite
              fields)
``cases``     the fault study's case catalogue: :class:`FaultCase`, :data:`FAULT_CASES`
``evaluate``  a case's run against the fault-free run: :class:`FaultResult`,
              :func:`command_violations`, :data:`TRACKING_STATUSES`
``report``    the fault study's table and figure: :func:`fault_table_rows`,
              :func:`fault_table_markdown`, :func:`plot_fault_study`
``study``     the fault study's runs: :func:`run_closed_loop`, :func:`run_fault_case`,
              :func:`run_fault_study`; the public names of ``cases``, ``evaluate`` and ``report``
              are importable from it too
``campaign``  the fault campaign: every case x scenario x payload x seed through a campaign spec
              (:func:`run_fault_campaign`, :func:`summarise`, :func:`write_fault_campaign`)
``figure``    the fault-campaign figure
(:func:`~trackmpc.analysis.reliability.figure.plot_fault_campaign`)
``longrun``   :func:`long_run`: minutes of closed loop against a synthetic plant (leaks, drift)
============  =====================================================================================

Every public name is importable from here.  The fault-study figure is drawn by
:mod:`trackmpc.plots.reliability`, the campaign's by :mod:`trackmpc.analysis.reliability.figure`;
importing this package does not import matplotlib.
"""

from trackmpc.analysis.reliability.campaign import (
    FAULT_CAMPAIGN_FILES,
    FaultTask,
    fault_tasks,
    run_fault_campaign,
    run_fault_task,
    summarise,
    write_fault_campaign,
)
from trackmpc.analysis.reliability.inject import (
    MEASUREMENT_FIELDS,
    ControllerFault,
    FaultInjectingController,
)
from trackmpc.analysis.reliability.longrun import LongRunResult, long_run
from trackmpc.analysis.reliability.study import (
    FAULT_CASES,
    FAULT_TABLE_HEADER,
    TRACKING_STATUSES,
    FaultCase,
    FaultResult,
    command_violations,
    fault_table_markdown,
    fault_table_rows,
    plot_fault_study,
    run_closed_loop,
    run_fault_case,
    run_fault_study,
)

__all__ = [
    "FAULT_CAMPAIGN_FILES",
    "FAULT_CASES",
    "FAULT_TABLE_HEADER",
    "MEASUREMENT_FIELDS",
    "TRACKING_STATUSES",
    "ControllerFault",
    "FaultCase",
    "FaultInjectingController",
    "FaultResult",
    "FaultTask",
    "LongRunResult",
    "command_violations",
    "fault_table_markdown",
    "fault_tasks",
    "fault_table_rows",
    "long_run",
    "plot_fault_study",
    "run_closed_loop",
    "run_fault_campaign",
    "run_fault_case",
    "run_fault_study",
    "run_fault_task",
    "summarise",
    "write_fault_campaign",
]
