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
``report``    the fault study's table: :func:`fault_table_rows`, :func:`fault_table_markdown`
``study``     the fault study's runs: :func:`run_closed_loop`, :func:`run_fault_case`,
              :func:`run_fault_study`
``campaign``  the fault campaign: every case x scenario x payload x seed through a campaign spec
              (:func:`run_fault_campaign`, :func:`summarise`, :func:`write_fault_campaign`)
``longrun``   :func:`long_run`: minutes of closed loop against a synthetic plant (leaks, drift)
============  =====================================================================================

Every public name is importable from here.  The figures are drawn by
:mod:`trackmpc.plots.reliability` (the study) and :mod:`trackmpc.plots.fault_campaign`.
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
from trackmpc.analysis.reliability.cases import FAULT_CASES, FaultCase
from trackmpc.analysis.reliability.evaluate import (
    TRACKING_STATUSES,
    FaultResult,
    command_violations,
)
from trackmpc.analysis.reliability.inject import (
    MEASUREMENT_FIELDS,
    ControllerFault,
    FaultInjectingController,
)
from trackmpc.analysis.reliability.longrun import LongRunResult, long_run
from trackmpc.analysis.reliability.report import (
    FAULT_TABLE_HEADER,
    fault_table_markdown,
    fault_table_rows,
)
from trackmpc.analysis.reliability.study import run_closed_loop, run_fault_case, run_fault_study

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
    "run_closed_loop",
    "run_fault_campaign",
    "run_fault_case",
    "run_fault_study",
    "run_fault_task",
    "summarise",
    "write_fault_campaign",
]
