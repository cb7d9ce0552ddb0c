"""Logs: MCAP with ROS 2 schemas (write and read), offline slip identification, open-loop replay.

* :mod:`trackmpc.logs.mcap_io` -- :func:`write_mcap` (whole log) and :class:`McapLogWriter`
  (step by step), :func:`read_mcap`, :func:`load_log`
  (``.mcap``, ``.parquet`` or ``.csv`` to a RunLog);
* :mod:`trackmpc.logs.identify` -- :func:`identify_slip` (k1..k6 with error bars) and the
  goodness-of-fit figure (:func:`fit_figure`); :mod:`trackmpc.logs.prior` -- the YAML prior
  (:func:`prior_to_yaml`, :func:`load_prior`; :func:`apply_prior` starts a controller's estimator
  from it);
* :mod:`trackmpc.logs.messages` -- ROS 2 messages as dicts and duck-typed readers (shared by the
  MCAP writer and the ROS 2 nodes);
* :mod:`trackmpc.logs.replay` -- :func:`replay` (recorded measurements through a new controller).
"""

from trackmpc.logs.identify import (
    Identification,
    IdentifyConfig,
    SlipFit,
    SlipPrior,
    apply_prior,
    fit_figure,
    identify_slip,
    load_prior,
    prior_to_yaml,
)
from trackmpc.logs.mcap_io import McapLogWriter, MeasurementSource, load_log, read_mcap, write_mcap
from trackmpc.logs.replay import ReplayReport, log_measurements, replay

__all__ = [
    "Identification",
    "IdentifyConfig",
    "McapLogWriter",
    "MeasurementSource",
    "ReplayReport",
    "SlipFit",
    "SlipPrior",
    "apply_prior",
    "fit_figure",
    "identify_slip",
    "load_log",
    "load_prior",
    "log_measurements",
    "prior_to_yaml",
    "read_mcap",
    "replay",
    "write_mcap",
]
