"""MCAP logs with ROS 2 message schemas: a :class:`~trackmpc.sim.runlog.RunLog` out, and back in.

(Named ``mcap_io`` so that it does not shadow the ``mcap`` package.)  The file opens in Foxglove
and with any MCAP reader; the schemas are the ROS 2 Jazzy message definitions
(:mod:`trackmpc.logs.msgdefs`), the messages are CDR-encoded by ``mcap-ros2-support``.  Frames
follow REP 103/105: positions in ``map`` (X east, Y north, Z up), the body is ``base_link``;
angles are Z-Y-X Euler angles carried as quaternions (:mod:`trackmpc.logs.frames`).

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
MCAP metadata record ``trackmpc.run`` (``json``: the metadata dict; plus ``start_time_ns`` and a few
flat keys for other tools).

Reading back: :func:`read_mcap` rebuilds a RunLog, one row per ``/trackmpc/cmd`` message; other
messages are matched to rows by log time.  Truth angles come back through quaternions (to about
1e-15 rad; the yaw is unwrapped again), everything else exactly.
"""

from __future__ import annotations

import json
import math
import os
from collections import defaultdict
from enum import Enum
from pathlib import Path
from typing import Any

import numpy as np

from trackmpc.errors import InvalidParameterError
from trackmpc.interfaces import FixQuality
from trackmpc.logs.frames import euler_from_quaternion, ns_from_seconds
from trackmpc.logs.messages import (
    DIAGNOSTIC_OK,
    WORLD_FRAME,
    diagnostic_array,
    diagnostic_level,
    diagnostic_status,
    float64_array,
    header,
    imu,
    joint_speeds,
    joint_state,
    odometry,
    pose,
    pose_of,
    stamp_ns,
)
from trackmpc.logs.msgdefs import message_definition
from trackmpc.sim.runlog import COLUMNS, RunLog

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

METADATA_NAME = "trackmpc.run"

#: topic -> ROS 2 message type.
TOPICS: dict[str, str] = {
    "/trackmpc/odom/true": "nav_msgs/msg/Odometry",
    "/trackmpc/odom/measured": "nav_msgs/msg/Odometry",
    "/trackmpc/imu": "sensor_msgs/msg/Imu",
    "/trackmpc/track_speeds": "sensor_msgs/msg/JointState",
    "/trackmpc/track_speeds/true": "sensor_msgs/msg/JointState",
    "/trackmpc/cmd": "std_msgs/msg/Float64MultiArray",
    "/trackmpc/reference": "geometry_msgs/msg/PoseStamped",
    "/trackmpc/diagnostics": "diagnostic_msgs/msg/DiagnosticArray",
    "/trackmpc/measurement": "std_msgs/msg/Float64MultiArray",
}
_TRUTH_TOPICS = ("/trackmpc/odom/true", "/trackmpc/track_speeds/true")

#: Order of /trackmpc/measurement's data (RunLog column names).
MEASUREMENT_FIELDS: tuple[str, ...] = (
    "t_s",
    "meas_t_s",
    "meas_x_m",
    "meas_y_m",
    "meas_theta_rad",
    "meas_pitch_rad",
    "meas_roll_rad",
    "meas_v_sl_mps",
    "meas_v_sr_mps",
)
_CMD_FIELDS = ("cmd_v_sl_mps", "cmd_v_sr_mps")

_CONTROLLER_STATUS = "trackmpc: controller"
_REFERENCE_STATUS = "trackmpc: reference"
_TRUTH_STATUS = "trackmpc: simulator truth"
_GNSS_STATUS = "trackmpc: gnss"
_DIAGNOSTIC_KEYS: dict[str, tuple[str, ...]] = {
    _CONTROLLER_STATUS: (
        "status",
        "faults",
        "solve_ms",
        "step_ms",
        "iterations",
        "slack",
        "deadline_missed",
        "k1",
        "k2",
        "k3",
        "k4",
        "k5",
        "k6",
        "est_yl_m",
        "est_yr_m",
        "est_xc_m",
        "ctrl_ref_t_s",
    ),
    _REFERENCE_STATUS: ("ref_t_s", "ref_s_m", "ref_curvature_per_m", "ref_speed_mps"),
    _TRUTH_STATUS: ("true_yl_m", "true_yr_m", "true_xc_m"),
    _GNSS_STATUS: ("meas_fix_quality", "meas_position_sigma_m"),
}


class MeasurementSource(str, Enum):
    """Where :func:`read_mcap` takes the measurement columns from."""

    AUTO = "auto"  # /trackmpc/measurement when present, else the typed sensor topics
    RAW = "raw"  # /trackmpc/measurement only
    TYPED = "typed"  # /trackmpc/odom/measured, /trackmpc/imu, /trackmpc/track_speeds


# -- writing -----------------------------------------------------------------------------------
def step_diagnostics(ns: int, row: dict[str, Any], with_truth: bool) -> dict[str, Any]:
    """The ``/trackmpc/diagnostics`` message (a dict) of one step's RunLog row."""
    statuses = []
    for name, keys in _DIAGNOSTIC_KEYS.items():
        if name == _TRUTH_STATUS and not with_truth:
            continue
        message = str(row["status"]) if name == _CONTROLLER_STATUS else ""
        level = diagnostic_level(message) if name == _CONTROLLER_STATUS else DIAGNOSTIC_OK
        statuses.append(diagnostic_status(name, level, message, {k: row[k] for k in keys}))
    return diagnostic_array(ns, statuses)


def _step_messages(
    row: dict[str, Any], start_ns: int, with_truth: bool
) -> list[tuple[str, dict[str, Any], int]]:
    """(topic, message, log time) of one control step."""
    t_ns = ns_from_seconds(row["t_s"], start_ns)
    m_ns = ns_from_seconds(row["meas_t_s"], start_ns) if math.isfinite(row["meas_t_s"]) else t_ns
    out = []
    if with_truth:
        true_pose = pose(
            row["true_x_m"],
            row["true_y_m"],
            row["true_z_m"],
            row["true_theta_rad"],
            row["true_pitch_rad"],
            row["true_roll_rad"],
        )
        out.append(
            (
                "/trackmpc/odom/true",
                odometry(
                    t_ns, true_pose, row["true_vx_mps"], row["true_vy_mps"], row["true_omega_radps"]
                ),
            )
        )
        out.append(
            (
                "/trackmpc/track_speeds/true",
                joint_state(t_ns, row["true_v_sl_mps"], row["true_v_sr_mps"]),
            )
        )
    measured = pose(row["meas_x_m"], row["meas_y_m"], 0.0, row["meas_theta_rad"])
    out += [
        ("/trackmpc/odom/measured", odometry(m_ns, measured, 0.0, 0.0, 0.0)),
        ("/trackmpc/imu", imu(m_ns, row["meas_pitch_rad"], row["meas_roll_rad"])),
        ("/trackmpc/track_speeds", joint_state(m_ns, row["meas_v_sl_mps"], row["meas_v_sr_mps"])),
        ("/trackmpc/cmd", float64_array(("v_sl_mps", "v_sr_mps"), [row[c] for c in _CMD_FIELDS])),
        (
            "/trackmpc/reference",
            {
                "header": header(t_ns, WORLD_FRAME),
                "pose": pose(
                    row["ref_x_m"],
                    row["ref_y_m"],
                    row["ref_z_m"],
                    row["ref_theta_rad"],
                    row["ref_pitch_rad"],
                    row["ref_roll_rad"],
                ),
            },
        ),
        ("/trackmpc/diagnostics", step_diagnostics(t_ns, row, with_truth)),
        (
            "/trackmpc/measurement",
            float64_array(MEASUREMENT_FIELDS, [float(row[c]) for c in MEASUREMENT_FIELDS]),
        ),
    ]
    return [(topic, msg, t_ns) for topic, msg in out]


class McapLogWriter:
    """An MCAP log written one control step at a time (the ROS 2 nodes stream their logs).

    Steps go to a temporary file beside ``path`` (``.<name>.part``) as they come; :meth:`close`
    adds the run metadata and renames it to ``path``, so a finished log appears whole, and a
    process that dies leaves only the partial file (which MCAP readers can still recover).

    Parameters
    ----------
    path : str or Path
        The log to write.
    with_truth : bool
        Write the simulation-truth topics (``/trackmpc/odom/true``, ``.../track_speeds/true``)
        and the ``trackmpc: simulator truth`` diagnostics.
    start_time_ns : int
        Time of ``t_s = 0`` on the file's clock (ns since the Unix epoch); 0 keeps simulation time.
    """

    def __init__(self, path: str | Path, *, with_truth: bool, start_time_ns: int = 0) -> None:
        from mcap_ros2.writer import Writer

        if (
            isinstance(start_time_ns, bool)
            or not isinstance(start_time_ns, (int, np.integer))
            or start_time_ns < 0
        ):
            raise InvalidParameterError(
                f"write_mcap.start_time_ns = {start_time_ns!r} is not "
                "allowed: it must be an integer >= 0"
            )
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self.start_time_ns = int(start_time_ns)
        self.with_truth = bool(with_truth)
        self.steps = 0
        self._part = self.path.with_name(f".{self.path.name}.part")
        self._file = self._part.open("wb")
        self._writer = Writer(self._file)
        self._schemas: dict[str, Any] = {}
        for topic, type_name in TOPICS.items():
            if (self.with_truth or topic not in _TRUTH_TOPICS) and type_name not in self._schemas:
                self._schemas[type_name] = self._writer.register_msgdef(
                    type_name, message_definition(type_name)
                )

    def write_row(self, row: dict[str, Any]) -> None:
        """Write the messages of one control step (a RunLog row: every column, plain scalars)."""
        row = {name: _python(value) for name, value in row.items()}
        for topic, message, ns in _step_messages(row, self.start_time_ns, self.with_truth):
            self._writer.write_message(
                topic,
                self._schemas[TOPICS[topic]],
                message,
                log_time=ns,
                publish_time=ns,
                sequence=self.steps,
            )
        self.steps += 1

    def close(self, metadata: dict[str, Any]) -> Path:
        """Add the run metadata (the ``trackmpc.run`` record), finish the file, rename it."""
        self._writer.add_metadata(
            METADATA_NAME,
            {
                "json": json.dumps(metadata, default=str),
                "start_time_ns": str(self.start_time_ns),
                **{
                    k: str(metadata.get(k, ""))
                    for k in ("scenario", "variant", "seed", "trackmpc_version")
                },
            },
        )
        self._writer.finish()
        self._file.flush()
        os.fsync(self._file.fileno())
        self._file.close()
        os.replace(self._part, self.path)
        return self.path

    def abort(self) -> None:
        """Drop the partial file."""
        self._file.close()
        self._part.unlink(missing_ok=True)


def write_mcap(log: RunLog, path: str | Path, start_time_ns: int = 0) -> Path:
    """Write a run log as an MCAP file with ROS 2 schemas (topics: see the module docstring).

    Parameters
    ----------
    log : RunLog
    path : str or Path
        Output file; written atomically (temporary file, then rename).
    start_time_ns : int
        Time of ``t_s = 0`` on the file's clock (ns since the Unix epoch); 0 keeps simulation time.

    Returns
    -------
    Path
        ``path``.
    """
    writer = McapLogWriter(
        path, with_truth=bool(np.any(np.isfinite(log["true_x_m"]))), start_time_ns=start_time_ns
    )
    try:
        columns = {name: log[name] for name in COLUMNS}
        for i in range(len(log)):
            writer.write_row({name: values[i] for name, values in columns.items()})
    except BaseException:
        writer.abort()
        raise
    return writer.close(log.metadata)


def _python(value: Any) -> Any:
    """NumPy scalar -> Python scalar (the CDR encoder wants plain floats, ints, strings)."""
    return value.item() if isinstance(value, np.generic) else value


# -- reading -----------------------------------------------------------------------------------
def _parse(key: str, text: str) -> Any:
    if key in ("status", "faults", "meas_fix_quality"):
        return text
    if key == "iterations":
        return int(text)
    if key == "deadline_missed":
        return text == "true"
    return float(text)


def _empty_columns(n: int) -> dict[str, np.ndarray]:
    cols = {name: np.full(n, np.nan) for name in COLUMNS}
    cols["iterations"] = np.zeros(n, dtype=np.int64)
    cols["deadline_missed"] = np.zeros(n, dtype=np.bool_)
    cols["status"] = np.full(n, "", dtype=object)
    cols["faults"] = np.full(n, "", dtype=object)
    cols["meas_fix_quality"] = np.full(n, FixQuality.RTK_FIXED.value, dtype=object)
    return cols


def _fill_typed_measurements(
    cols: dict[str, np.ndarray], rows: dict[str, list], start_ns: int
) -> None:
    for i, msg in rows.get("/trackmpc/odom/measured", []):
        x, y, _, yaw, _, _ = pose_of(msg.pose.pose)
        cols["meas_x_m"][i], cols["meas_y_m"][i], cols["meas_theta_rad"][i] = x, y, yaw
        # integer first: an epoch in float64 s has 0.2 us steps
        cols["meas_t_s"][i] = (stamp_ns(msg) - start_ns) * 1e-9
    for i, msg in rows.get("/trackmpc/imu", []):
        q = msg.orientation  # the log's IMU carries roll and pitch (no REP 145 flag to honour)
        _, cols["meas_pitch_rad"][i], cols["meas_roll_rad"][i] = euler_from_quaternion(
            [q.x, q.y, q.z, q.w]
        )
    for i, msg in rows.get("/trackmpc/track_speeds", []):
        cols["meas_v_sl_mps"][i], cols["meas_v_sr_mps"][i] = joint_speeds(msg)


def _fill_truth(cols: dict[str, np.ndarray], rows: dict[str, list]) -> None:
    yaw = np.full(len(cols["t_s"]), np.nan)
    for i, msg in rows.get("/trackmpc/odom/true", []):
        tw = msg.twist.twist
        (
            cols["true_x_m"][i],
            cols["true_y_m"][i],
            cols["true_z_m"][i],
            yaw[i],
            cols["true_pitch_rad"][i],
            cols["true_roll_rad"][i],
        ) = pose_of(msg.pose.pose)
        cols["true_vx_mps"][i], cols["true_vy_mps"][i] = tw.linear.x, tw.linear.y
        cols["true_omega_radps"][i] = tw.angular.z
    finite = np.isfinite(yaw)
    yaw[finite] = np.unwrap(yaw[finite])  # the RunLog's truth heading is continuous
    cols["true_theta_rad"] = yaw
    for i, msg in rows.get("/trackmpc/track_speeds/true", []):
        cols["true_v_sl_mps"][i], cols["true_v_sr_mps"][i] = msg.velocity[0], msg.velocity[1]


def _fill_reference(cols: dict[str, np.ndarray], rows: dict[str, list]) -> None:
    for i, msg in rows.get("/trackmpc/reference", []):
        (
            cols["ref_x_m"][i],
            cols["ref_y_m"][i],
            cols["ref_z_m"][i],
            cols["ref_theta_rad"][i],
            cols["ref_pitch_rad"][i],
            cols["ref_roll_rad"][i],
        ) = pose_of(msg.pose)


def _fill_diagnostics(cols: dict[str, np.ndarray], rows: dict[str, list]) -> None:
    for i, msg in rows.get("/trackmpc/diagnostics", []):
        for status in msg.status:
            if status.name in _DIAGNOSTIC_KEYS:
                for kv in status.values:
                    if kv.key in cols:
                        cols[kv.key][i] = _parse(kv.key, kv.value)


def _read_messages(path: Path) -> tuple[dict[str, Any], dict[str, list[tuple[int, Any]]]]:
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    by_topic: dict[str, list[tuple[int, Any]]] = defaultdict(list)
    record: dict[str, Any] = {}
    with path.open("rb") as fh:
        reader = make_reader(fh, decoder_factories=[DecoderFactory()])
        for meta in reader.iter_metadata():
            if meta.name == METADATA_NAME:
                record = dict(meta.metadata)
        for _, channel, message, decoded in reader.iter_decoded_messages(topics=list(TOPICS)):
            by_topic[channel.topic].append((message.log_time, decoded))
    return record, by_topic


def read_mcap(
    path: str | Path, measurement_source: MeasurementSource | str = MeasurementSource.AUTO
) -> RunLog:
    """Read an MCAP file written by :func:`write_mcap` (or by the trackmpc node) into a RunLog.

    Parameters
    ----------
    path : str or Path
    measurement_source : MeasurementSource
        Take the ``meas_*`` columns from ``/trackmpc/measurement`` (exact), from the typed sensor
        topics (how a log recorded from other ROS nodes would carry them), or the first available.

    Returns
    -------
    RunLog
        One row per ``/trackmpc/cmd`` message, in log-time order; columns without a source
        (truth in a field log) are NaN, and the metadata is the file's ``trackmpc.run`` record.
    """
    path = Path(path)
    try:
        source = MeasurementSource(measurement_source)
    except ValueError:
        allowed = ", ".join(m.value for m in MeasurementSource)
        raise InvalidParameterError(
            f"read_mcap.measurement_source = {measurement_source!r} is "
            f"not allowed: choose one of {allowed}"
        ) from None
    record, by_topic = _read_messages(path)
    steps = sorted({ns for ns, _ in by_topic.get("/trackmpc/cmd", [])})
    if not steps:
        raise InvalidParameterError(
            f"MCAP file {path} is not allowed: it has no /trackmpc/cmd "
            "messages, so it is not a trackmpc log"
        )
    index = {ns: i for i, ns in enumerate(steps)}
    rows = {
        topic: [(index[ns], msg) for ns, msg in messages if ns in index]
        for topic, messages in by_topic.items()
    }
    start_ns = int(record.get("start_time_ns", "0"))
    cols = _empty_columns(len(steps))
    cols["t_s"] = (np.array(steps, dtype=np.int64) - start_ns) * 1e-9
    for i, msg in rows.get("/trackmpc/cmd", []):
        cols["cmd_v_sl_mps"][i], cols["cmd_v_sr_mps"][i] = msg.data[0], msg.data[1]
    raw = rows.get("/trackmpc/measurement", [])
    if source is MeasurementSource.RAW and not raw:
        raise InvalidParameterError(
            f"MCAP file {path} is not allowed with measurement_source "
            "'raw': it has no /trackmpc/measurement messages"
        )
    if raw and source is not MeasurementSource.TYPED:
        for i, msg in raw:
            for name, value in zip(MEASUREMENT_FIELDS, msg.data):
                cols[name][i] = value
    else:
        _fill_typed_measurements(cols, rows, start_ns)
    _fill_truth(cols, rows)
    _fill_reference(cols, rows)
    _fill_diagnostics(cols, rows)
    metadata = json.loads(record["json"]) if "json" in record else {}
    return RunLog(cols, metadata)


def load_log(path: str | Path) -> RunLog:
    """A run log from ``.mcap`` (:func:`read_mcap`) or ``.parquet`` / ``.csv`` (RunLog.load)."""
    path = Path(path)
    if path.suffix == ".mcap":
        return read_mcap(path)
    return RunLog.load(path)
