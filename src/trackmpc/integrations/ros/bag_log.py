"""A ROS 2 bag of a vehicle's own topics (sqlite3 or MCAP storage) as a run log, read with the
``rosbags`` library (pure Python: no ROS installation).

The topic map is a YAML mapping with the node's own parameter names
(:mod:`~trackmpc.integrations.ros.params`): ``pose_source`` (``navsatfix`` or ``odometry``),
``heading_source`` (``imu`` or ``topic``; with ``navsatfix``), ``attitude_source`` (``imu`` or
``pose``), ``rtk_fixed_max_sigma_m`` and ``topics`` (``fix``, ``odometry``, ``heading``, ``imu``,
``joint_states``, ``left_joint``, ``right_joint``, ``encoder_velocity_scale``, ``command``,
``datum_*``). NavSatFix positions go to the local ENU frame of the datum (the first fix when the
map gives none, said in the notes); every topic is interpolated to the pose topic's times by its
header stamp (the bag's receive time when a message has none), then the log is resampled to the
control period as a vehicle's CSV is (:func:`trackmpc.io.vehicle_log.vehicle_log_from_arrays`).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from trackmpc.errors import InvalidParameterError
from trackmpc.integrations.ros.convert import LocalFrame, fix_quality, position_sigma
from trackmpc.integrations.ros.params import (
    AttitudeInput,
    HeadingSource,
    NodeParams,
    PoseSource,
    TopicParams,
)
from trackmpc.io import ros_messages as msgs
from trackmpc.io.runlog import RunLog
from trackmpc.io.vehicle_log import vehicle_log_from_arrays

__all__ = ["BAG_MAP_KEYS", "read_bag", "read_topic_map"]

#: The node parameters a topic map may set (besides ``topics``).
BAG_MAP_KEYS = ("pose_source", "heading_source", "attitude_source", "rtk_fixed_max_sigma_m")


def read_topic_map(source: str | Path | Mapping[str, Any] | None) -> tuple[NodeParams, TopicParams]:
    """The node and topic parameters of a topic map (a YAML path or a mapping; None: defaults)."""
    if source is None:
        doc: Any = {}
    elif isinstance(source, Mapping):
        doc = dict(source)
    else:
        try:
            doc = yaml.safe_load(Path(source).read_text()) or {}
        except (OSError, yaml.YAMLError) as exc:
            raise InvalidParameterError(f"topic map {source} is not allowed: {exc}") from None
    if not isinstance(doc, dict):
        raise InvalidParameterError(f"topic map {source} is not allowed: it must be a mapping")
    unknown = sorted(set(doc) - set(BAG_MAP_KEYS) - {"topics"})
    if unknown:
        raise InvalidParameterError(
            f"topic map key {unknown[0]!r} is not allowed: use {', '.join(BAG_MAP_KEYS)} or topics"
        )
    topics = doc.get("topics") or {}
    known = {f.name for f in dataclasses.fields(TopicParams)}
    bad = sorted(set(topics) - known)
    if bad:
        raise InvalidParameterError(
            f"topic map topics.{bad[0]} is not allowed: use {', '.join(sorted(known))}"
        )
    node = NodeParams(**{k: doc[k] for k in BAG_MAP_KEYS if k in doc})
    return node, TopicParams(**topics)


def _stamp_ns(msg: Any, bag_ns: int) -> int:
    ns = msgs.stamp_ns(msg) if hasattr(msg, "header") else None
    return int(ns if ns else bag_ns)


def read_bag(
    path: str | Path,
    topic_map: str | Path | Mapping[str, Any] | None = None,
    period_s: float = 0.1,
) -> RunLog:
    """A vehicle's ROS 2 bag (a rosbag2 folder, a ``.db3`` or an ``.mcap`` file) as a run log.

    Raises
    ------
    InvalidParameterError
        One line for a bag that cannot be read or lacks a topic the map names.
    """
    try:
        from rosbags.highlevel import AnyReader
        from rosbags.typesys import Stores, get_typestore
    except ImportError:  # pragma: no cover - the extra is part of the test install
        raise InvalidParameterError(
            "reading a ROS 2 bag needs the optional extra 'bags' (pip install 'trackmpc[bags]')"
        ) from None
    path = Path(path)
    node, topics = read_topic_map(topic_map)
    navsat = node.pose_source is PoseSource.NAVSATFIX
    wanted = {
        "pose": topics.fix if navsat else topics.odometry,
        "heading": topics.heading
        if navsat and node.heading_source is HeadingSource.TOPIC
        else None,
        "imu": topics.imu
        if node.attitude_source is AttitudeInput.IMU
        or (navsat and node.heading_source is HeadingSource.IMU)
        else None,
        "joints": topics.joint_states,
        "command": topics.command,
    }
    series: dict[str, list[tuple[float, ...]]] = {k: [] for k in wanted}
    quality: list[str] = []
    notes: list[str] = []
    frame: LocalFrame | None = None
    start_ns: int | None = None
    if (topics.datum_latitude_deg, topics.datum_longitude_deg) != (0.0, 0.0):
        frame = LocalFrame(
            topics.datum_latitude_deg, topics.datum_longitude_deg, topics.datum_altitude_m
        )
    try:
        reader = AnyReader([path], default_typestore=get_typestore(Stores.ROS2_JAZZY))
        reader.open()
    except Exception as exc:  # a corrupt or unknown file: one line
        raise InvalidParameterError(f"bag {path} is not allowed: {exc}") from None
    try:
        present = {c.topic for c in reader.connections}
        for role in ("pose", "joints"):
            if wanted[role] not in present:
                raise InvalidParameterError(
                    f"bag {path}: topic {wanted[role]!r} ({role}) is missing: the bag has "
                    f"{', '.join(sorted(present))}; set it in the topic map"
                )
        by_topic = {v: k for k, v in wanted.items() if v is not None and v in present}
        connections = [c for c in reader.connections if c.topic in by_topic]
        for conn, bag_ns, raw in reader.messages(connections=connections):
            role = by_topic[conn.topic]
            msg: Any = reader.deserialize(raw, conn.msgtype)
            # times in s from the bag's first message: epoch seconds as a float would lose
            # 0.2 us of resolution
            stamp = _stamp_ns(msg, bag_ns)
            start_ns = stamp if start_ns is None else start_ns
            t = 1e-9 * (stamp - start_ns)
            if role == "pose" and navsat:
                sigma = position_sigma(msg.position_covariance_type, msg.position_covariance)
                q = fix_quality(msg.status.status, sigma, node.rtk_fixed_max_sigma_m)
                x = y = math.nan
                if q.value != "none" and math.isfinite(msg.latitude):
                    if frame is None:
                        frame = LocalFrame(msg.latitude, msg.longitude, msg.altitude)
                        notes.append(
                            f"ENU origin: the first fix ({msg.latitude:.7f}, "
                            f"{msg.longitude:.7f}, {msg.altitude:.2f} m)"
                        )
                    x, y, _ = frame.to_enu(msg.latitude, msg.longitude, msg.altitude)
                series["pose"].append((t, x, y, math.nan, math.nan, math.nan))
                quality.append(q.value)
            elif role == "pose":
                x, y, _, yaw, pitch, roll = msgs.pose_of(msg.pose.pose)
                series["pose"].append((t, x, y, yaw, pitch, roll))
                quality.append("rtk_fixed")
            elif role == "heading":
                series["heading"].append((t, float(msg.data)))
            elif role == "imu":
                series["imu"].append((t, *msgs.imu_orientation(msg)))
            elif role == "joints":
                left, right = msgs.joint_speeds(msg, (topics.left_joint, topics.right_joint))
                s = topics.encoder_velocity_scale
                series["joints"].append((t, left * s, right * s))
            else:
                data = list(msg.data)
                if len(data) >= 2:
                    series["command"].append((t, float(data[0]), float(data[1])))
    finally:
        reader.close()
    log = _assemble(path, node, series, quality, notes, period_s)
    log.metadata["start_ns"] = start_ns  # the stamp that t = 0 is
    return log


def _at(t: np.ndarray, rows: list[tuple[float, ...]], column: int, angle: bool = False) -> Any:
    if not rows:
        return None
    a = np.array(sorted(rows))
    values = np.unwrap(a[:, column]) if angle else a[:, column]
    out = np.interp(t, a[:, 0], values, left=math.nan, right=math.nan)
    return np.arctan2(np.sin(out), np.cos(out)) if angle else out


def _assemble(
    path: Path,
    node: NodeParams,
    series: dict[str, list[tuple[float, ...]]],
    quality: list[str],
    notes: list[str],
    period_s: float,
) -> RunLog:
    order = np.argsort([r[0] for r in series["pose"]], kind="stable")
    pose = np.array(series["pose"], dtype=float)[order]
    if pose.shape[0] < 2:
        raise InvalidParameterError(f"bag {path}: fewer than two pose messages")
    keep = np.r_[True, np.diff(pose[:, 0]) > 0.0]  # a repeated stamp: the first message
    pose, fixes = pose[keep], [quality[i] for i in order[keep]]
    t = pose[:, 0]
    data: dict[str, Any] = {"t_s": t, "x_m": pose[:, 1], "y_m": pose[:, 2]}
    if node.pose_source is PoseSource.ODOMETRY:
        data["theta_rad"] = pose[:, 3]
        if node.attitude_source is AttitudeInput.POSE:
            data["pitch_rad"], data["roll_rad"] = pose[:, 4], pose[:, 5]
    elif node.heading_source is HeadingSource.TOPIC:
        data["theta_rad"] = _at(t, series["heading"], 1, angle=True)
    elif node.heading_source is HeadingSource.IMU:
        data["theta_rad"] = _at(t, series["imu"], 1, angle=True)
    if node.attitude_source is AttitudeInput.IMU:
        data["pitch_rad"], data["roll_rad"] = _at(t, series["imu"], 2), _at(t, series["imu"], 3)
    data["v_sl_mps"], data["v_sr_mps"] = _at(t, series["joints"], 1), _at(t, series["joints"], 2)
    if series["command"]:
        data["u_sl_mps"] = _at(t, series["command"], 1)
        data["u_sr_mps"] = _at(t, series["command"], 2)
    data = {k: v for k, v in data.items() if v is not None}
    meta = {"source": "ROS 2 bag", "file": str(path)}
    log = vehicle_log_from_arrays(data, fixes, meta, period_s, f"bag {path}: pose stamps")
    log.metadata["notes"] = notes + list(log.metadata.get("notes") or ())
    return log
