"""Reading MCAP logs back: :func:`read_mcap` rebuilds a :class:`~trackmpc.io.runlog.RunLog`.

One row per ``/trackmpc/cmd`` message; the other messages are matched to rows by log time, the
measurement columns come from ``/trackmpc/measurement`` or the typed sensor topics
(:class:`MeasurementSource`).  :func:`load_log` reads ``.mcap``, ``.parquet`` or ``.csv``.  Part
of :mod:`trackmpc.io.mcap` (the topics and how exactly each reads back), which re-exports
these names.
"""

from __future__ import annotations

import json
from collections import defaultdict
from enum import Enum
from pathlib import Path
from typing import Any

import numpy as np

from trackmpc.errors import InvalidParameterError
from trackmpc.interfaces import FixQuality
from trackmpc.io.mcap_topics import _DIAGNOSTIC_KEYS, MEASUREMENT_FIELDS, METADATA_NAME, TOPICS
from trackmpc.io.ros_frames import euler_from_quaternion
from trackmpc.io.ros_messages import joint_speeds, pose_of, stamp_ns
from trackmpc.io.runlog import COLUMNS, RunLog

__all__ = ["MeasurementSource", "load_log", "read_mcap"]


class MeasurementSource(str, Enum):
    """Where :func:`read_mcap` takes the measurement columns from."""

    AUTO = "auto"  # /trackmpc/measurement when present, else the typed sensor topics
    RAW = "raw"  # /trackmpc/measurement only
    TYPED = "typed"  # /trackmpc/odom/measured, /trackmpc/imu, /trackmpc/track_speeds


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
        (truth in a field log) are NaN, and the metadata is the file's ``trackmpc.run``
        record.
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
