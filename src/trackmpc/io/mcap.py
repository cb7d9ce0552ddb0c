"""MCAP logs with ROS 2 message schemas: a :class:`~trackmpc.io.runlog.RunLog` out, and back in.

(Named ``mcap_io`` so that it does not shadow the ``mcap`` package.)  The file opens in Foxglove
and with any MCAP reader; the schemas are the ROS 2 Jazzy message definitions
(:mod:`trackmpc.io.msgdefs`), the messages are CDR-encoded by ``mcap-ros2-support``.  Frames
follow REP 103/105: positions in ``map`` (X east, Y north, Z up), the body is ``base_link``;
angles are Z-Y-X Euler angles carried as quaternions (:mod:`trackmpc.io.ros_frames`).

Topics -- one message of each per control step, all logged at the step's instant
``log_time = start_time_ns + t_s`` (header stamps: the measurement's own time for sensor topics):

========================== ================================ ========================================
topic                      type                             content
========================== ================================ ========================================
/trackmpc/odom/true        nav_msgs/msg/Odometry            truth (simulation only): pose with z,
                                                            roll, pitch; body twist v_x, v_y, omega
/trackmpc/odom/measured    nav_msgs/msg/Odometry            GNSS pose x, y and heading (z not
                                                            measured: 0; roll/pitch are on
                                                            /trackmpc/imu)
/trackmpc/imu              sensor_msgs/msg/Imu              IMU roll and pitch as orientation (yaw
                                                            0: the heading is the GNSS's); no rates
                                                            (covariance[0] = -1, REP 145)
/trackmpc/track_speeds     sensor_msgs/msg/JointState       encoder track speeds (m/s) of
                                                            ``left_track``, ``right_track``
/trackmpc/track_speeds/true sensor_msgs/msg/JointState      actual track speeds (simulation only)
/trackmpc/cmd              std_msgs/msg/Float64MultiArray   the command ``[v_sl, v_sr]`` (m/s)
/trackmpc/reference        geometry_msgs/msg/PoseStamped    reference pose at the same time
/trackmpc/diagnostics      diagnostic_msgs/msg/DiagnosticArray  ``trackmpc: controller`` (status,
                                                            faults, solve/step ms, iterations,
                                                            slack, deadline, k1..k6, ICR in use,
                                                            tracked reference time), ``trackmpc:
                                                            reference`` (t, s, curvature, speed),
                                                            ``trackmpc: gnss`` (the receiver's fix
                                                            quality and 1-sigma) and, in simulation,
                                                            ``trackmpc: simulator truth`` (the
                                                            plant's ICR)
/trackmpc/measurement      std_msgs/msg/Float64MultiArray   the Measurement exactly as the
                                                            controller received it:
                                                            ``MEASUREMENT_FIELDS``
========================== ================================ ========================================

The typed topics are for people and ROS tools; the last one makes replay exact (a quaternion or a
nanosecond stamp does not carry a float64 angle or time bit for bit).  Diagnostic values are
``repr`` of the floats, so they read back exactly.  Non-finite values are written as they are
(NaN where a sensor gave nothing; in the typed topics a NaN angle makes the whole quaternion NaN,
so a NaN roll also hides the pitch there, not in /trackmpc/measurement).  The run metadata is the
MCAP metadata record ``trackmpc.scenario.run`` (``json``: the metadata dict; plus ``start_time_ns``
and a few
flat keys for other tools).

Reading back: :func:`read_mcap` rebuilds a RunLog, one row per ``/trackmpc/cmd`` message; other
messages are matched to rows by log time.  Truth angles come back through quaternions (to about
1e-15 rad; the yaw is unwrapped again), everything else exactly.

This module is the public face of the MCAP support: the writer is :mod:`trackmpc.io.mcap_writer`,
the reader :mod:`trackmpc.io.mcap_reader`, the layout they share (topics, fields, diagnostic keys)
:mod:`trackmpc.io.mcap_topics`; their names are importable from here.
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
