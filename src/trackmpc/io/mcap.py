"""MCAP logs with ROS 2 message schemas: a :class:`~trackmpc.io.runlog.RunLog` out, and back in.

The file opens in Foxglove and with any MCAP reader; the schemas are the ROS 2 Jazzy message
definitions (:mod:`trackmpc.io.msgdefs`), CDR-encoded by ``mcap-ros2-support``.  Frames follow
REP 103/105: positions in ``map`` (X east, Y north, Z up), the body is ``base_link``; angles are
Z-Y-X Euler angles carried as quaternions (:mod:`trackmpc.io.ros_frames`); speeds in m/s.

Each control step logs one message per topic (:data:`TOPICS`) at ``start_time_ns + t_s``: true
and measured odometry, IMU roll and pitch, encoder and true track speeds, the command
``[v_sl, v_sr]``, the reference pose, diagnostics, and ``/trackmpc/measurement``, the
Measurement exactly as the controller received it (:data:`MEASUREMENT_FIELDS`), which makes
replay exact.  The run metadata is the MCAP metadata record :data:`METADATA_NAME`.  The table of
the topics and their content is in ``docs/tooling-notes.md``.

:func:`write_mcap` and :class:`McapLogWriter` write a log; :func:`read_mcap` rebuilds a RunLog
(one row per ``/trackmpc/cmd`` message, other messages matched to rows by log time).  The writer
is :mod:`trackmpc.io.mcap_writer`, the reader :mod:`trackmpc.io.mcap_reader`, the layout they
share :mod:`trackmpc.io.mcap_topics`; their names are importable from here.
"""

from trackmpc.io.mcap_reader import MeasurementSource, load_log, read_mcap
from trackmpc.io.mcap_topics import MEASUREMENT_FIELDS, METADATA_NAME, TOPICS
from trackmpc.io.mcap_writer import McapLogWriter, step_diagnostics, write_mcap

__all__ = [
    "MEASUREMENT_FIELDS",
    "METADATA_NAME",
    "TOPICS",
    "McapLogWriter",
    "MeasurementSource",
    "load_log",
    "read_mcap",
    "step_diagnostics",
    "write_mcap",
]
