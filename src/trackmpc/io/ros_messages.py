"""ROS 2 messages as plain dicts (to write), and duck-typed readers (to read), in one place.

The MCAP writer (:mod:`trackmpc.io.mcap`) CDR-encodes these dicts with ``mcap-ros2-support``;
the ROS 2 nodes (:mod:`trackmpc.integrations.ros`) fill the same dicts into ``rclpy`` message
objects (:func:`trackmpc.integrations.ros.messages.to_ros`), so a message has one layout whether it
is logged or published.  The readers take any object with the message's attribute names: a message
decoded from an MCAP file or one received by an ``rclpy`` subscription.

Frames follow REP 103/105: positions in ``map`` (X east, Y north, Z up), the body is
``base_link`` (x forward, y left, z up); attitude is Z-Y-X Euler angles (yaw, pitch, roll)
carried as a quaternion (:mod:`trackmpc.io.ros_frames`).  Track speeds are the joints
``left_track`` and ``right_track`` of a ``sensor_msgs/JointState``, velocity in m/s.

REP 145 conventions used here: an ``Imu`` covariance whose element 0 is -1 means "this field is
not provided"; a ``NavSatFix`` carries its own 1-sigma accuracy as a diagonal covariance
(``COVARIANCE_TYPE_DIAGONAL_KNOWN``).
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping, Sequence
from typing import Any

import numpy as np

from trackmpc.interfaces import Status
from trackmpc.io.ros_frames import euler_from_quaternion, quaternion_from_euler, stamp

__all__ = [
    "BODY_FRAME",
    "DIAGNOSTIC_ERROR",
    "DIAGNOSTIC_OK",
    "DIAGNOSTIC_WARN",
    "TRACK_JOINTS",
    "WORLD_FRAME",
    "clock",
    "diagnostic_array",
    "diagnostic_level",
    "diagnostic_status",
    "float64",
    "float64_array",
    "format_value",
    "header",
    "imu",
    "imu_orientation",
    "joint_speeds",
    "joint_state",
    "navsatfix",
    "odometry",
    "path",
    "pose",
    "pose_of",
    "stamp_ns",
    "twist_stamped",
    "vector",
]

WORLD_FRAME = "map"
BODY_FRAME = "base_link"
TRACK_JOINTS = ("left_track", "right_track")

#: diagnostic_msgs/DiagnosticStatus levels.
DIAGNOSTIC_OK, DIAGNOSTIC_WARN, DIAGNOSTIC_ERROR = 0, 1, 2
_LEVELS = {
    Status.OK.value: DIAGNOSTIC_OK,
    Status.END_OF_PATH.value: DIAGNOSTIC_OK,
    Status.STOPPING.value: DIAGNOSTIC_ERROR,
    Status.STOPPED.value: DIAGNOSTIC_ERROR,
}

#: sensor_msgs/NavSatFix.position_covariance_type
COVARIANCE_TYPE_UNKNOWN, COVARIANCE_TYPE_DIAGONAL_KNOWN = 0, 2
_IMU_NOT_PROVIDED = [-1.0] + [0.0] * 8


# -- writing -----------------------------------------------------------------------------------
def header(ns: int, frame: str) -> dict[str, Any]:
    """``std_msgs/Header`` at ``ns`` nanoseconds."""
    return {"stamp": stamp(ns), "frame_id": frame}


def pose(
    x: float, y: float, z: float, yaw: float, pitch: float = 0.0, roll: float = 0.0
) -> dict[str, Any]:
    """``geometry_msgs/Pose`` (m; Z-Y-X Euler angles in rad)."""
    q = quaternion_from_euler(yaw, pitch, roll)
    return {
        "position": {"x": x, "y": y, "z": z},
        "orientation": {"x": float(q[0]), "y": float(q[1]), "z": float(q[2]), "w": float(q[3])},
    }


def vector(x: float = 0.0, y: float = 0.0, z: float = 0.0) -> dict[str, float]:
    """``geometry_msgs/Vector3``."""
    return {"x": x, "y": y, "z": z}


def odometry(
    ns: int,
    pose_dict: dict[str, Any],
    vx: float,
    vy: float,
    omega: float,
    *,
    frame: str = WORLD_FRAME,
    child_frame: str = BODY_FRAME,
    position_sigma_m: float = 0.0,
) -> dict[str, Any]:
    """``nav_msgs/Odometry``: pose in ``frame``, body twist (m/s, rad/s) in ``child_frame``;
    ``position_sigma_m`` > 0 sets the x and y variances of the pose covariance."""
    covariance = [0.0] * 36
    if position_sigma_m > 0.0 and math.isfinite(position_sigma_m):
        covariance[0] = covariance[7] = position_sigma_m**2
    return {
        "header": header(ns, frame),
        "child_frame_id": child_frame,
        "pose": {"pose": pose_dict, "covariance": covariance},
        "twist": {
            "twist": {"linear": vector(vx, vy), "angular": vector(z=omega)},
            "covariance": [0.0] * 36,
        },
    }


def imu(
    ns: int, pitch: float, roll: float, yaw: float = 0.0, *, frame: str = BODY_FRAME
) -> dict[str, Any]:
    """``sensor_msgs/Imu`` with the attitude as orientation and no rates (REP 145: not
    provided).  ``yaw`` 0 when the heading is not the IMU's (the MCAP log's convention)."""
    return {
        "header": header(ns, frame),
        "orientation": pose(0.0, 0.0, 0.0, yaw, pitch, roll)["orientation"],
        "orientation_covariance": [0.0] * 9,
        "angular_velocity": vector(),
        "angular_velocity_covariance": list(_IMU_NOT_PROVIDED),
        "linear_acceleration": vector(),
        "linear_acceleration_covariance": list(_IMU_NOT_PROVIDED),
    }


def joint_state(
    ns: int,
    v_sl: float,
    v_sr: float,
    *,
    names: Sequence[str] = TRACK_JOINTS,
    frame: str = BODY_FRAME,
) -> dict[str, Any]:
    """``sensor_msgs/JointState`` of the two tracks (velocity in the caller's unit, m/s here)."""
    return {
        "header": header(ns, frame),
        "name": list(names),
        "position": [],
        "velocity": [v_sl, v_sr],
        "effort": [],
    }


def navsatfix(
    ns: int,
    latitude_deg: float,
    longitude_deg: float,
    altitude_m: float,
    status: int,
    position_sigma_m: float,
    *,
    frame: str,
) -> dict[str, Any]:
    """``sensor_msgs/NavSatFix`` (GPS service) with a diagonal covariance from the receiver's
    1-sigma horizontal accuracy (vertical taken as twice that, as RTK receivers report)."""
    known = math.isfinite(position_sigma_m)
    sigma = position_sigma_m if known else 0.0
    cov = [sigma**2, 0.0, 0.0, 0.0, sigma**2, 0.0, 0.0, 0.0, (2.0 * sigma) ** 2]
    return {
        "header": header(ns, frame),
        "status": {"status": int(status), "service": 1},
        "latitude": latitude_deg,
        "longitude": longitude_deg,
        "altitude": altitude_m,
        "position_covariance": cov,
        "position_covariance_type": COVARIANCE_TYPE_DIAGONAL_KNOWN
        if known
        else COVARIANCE_TYPE_UNKNOWN,
    }


def twist_stamped(ns: int, v_x: float, omega: float, *, frame: str = BODY_FRAME) -> dict[str, Any]:
    """``geometry_msgs/TwistStamped``: forward speed (m/s) and yaw rate (rad/s)."""
    return {
        "header": header(ns, frame),
        "twist": {"linear": vector(v_x), "angular": vector(z=omega)},
    }


def path(
    ns: int, poses: Iterable[tuple[int, dict[str, Any]]], *, frame: str = WORLD_FRAME
) -> dict[str, Any]:
    """``nav_msgs/Path`` of ``(stamp ns, pose dict)`` pairs."""
    return {
        "header": header(ns, frame),
        "poses": [{"header": header(t, frame), "pose": p} for t, p in poses],
    }


def float64_array(labels: tuple[str, ...], values: list[float]) -> dict[str, Any]:
    """``std_msgs/Float64MultiArray``, one dimension labelled with the comma-joined labels."""
    n = len(values)
    return {
        "layout": {"dim": [{"label": ",".join(labels), "size": n, "stride": n}], "data_offset": 0},
        "data": values,
    }


def float64(value: float) -> dict[str, Any]:
    """``std_msgs/Float64``."""
    return {"data": value}


def clock(ns: int) -> dict[str, Any]:
    """``rosgraph_msgs/Clock``."""
    return {"clock": stamp(ns)}


def format_value(value: Any) -> str:
    """A diagnostic value: ``repr`` of a float (reads back exactly), ``true``/``false``."""
    if isinstance(value, (bool, np.bool_)):
        return "true" if value else "false"
    if isinstance(value, (int, np.integer)):
        return str(int(value))
    if isinstance(value, (float, np.floating)):
        return repr(float(value))
    return str(value)


def diagnostic_level(status: str) -> int:
    """DiagnosticStatus level of a controller status value (OK, WARN for degraded, ERROR for a
    stop)."""
    return _LEVELS.get(status, DIAGNOSTIC_WARN)


def diagnostic_status(
    name: str, level: int, message: str, values: Mapping[str, Any], *, hardware_id: str = "trackmpc"
) -> dict[str, Any]:
    """``diagnostic_msgs/DiagnosticStatus`` with ``values`` as key/value strings."""
    return {
        "level": level,
        "name": name,
        "message": message,
        "hardware_id": hardware_id,
        "values": [{"key": k, "value": format_value(v)} for k, v in values.items()],
    }


def diagnostic_array(ns: int, statuses: list[dict[str, Any]]) -> dict[str, Any]:
    """``diagnostic_msgs/DiagnosticArray``."""
    return {"header": header(ns, ""), "status": statuses}


# -- reading (any object with the message's attributes) -----------------------------------------
def stamp_ns(msg: Any) -> int:
    """The header stamp of a stamped message (ns)."""
    s = msg.header.stamp
    return int(s.sec) * 1_000_000_000 + int(s.nanosec)


def pose_of(p: Any) -> tuple[float, float, float, float, float, float]:
    """``(x, y, z, yaw, pitch, roll)`` of a ``geometry_msgs/Pose``."""
    q = p.orientation
    yaw, pitch, roll = euler_from_quaternion([q.x, q.y, q.z, q.w])
    return (
        float(p.position.x),
        float(p.position.y),
        float(p.position.z),
        float(yaw),
        float(pitch),
        float(roll),
    )


def imu_orientation(msg: Any) -> tuple[float, float, float]:
    """``(yaw, pitch, roll)`` of a ``sensor_msgs/Imu``; NaN when REP 145 says the orientation is
    not provided."""
    if len(msg.orientation_covariance) and float(msg.orientation_covariance[0]) == -1.0:
        return math.nan, math.nan, math.nan
    q = msg.orientation
    yaw, pitch, roll = euler_from_quaternion([q.x, q.y, q.z, q.w])
    return float(yaw), float(pitch), float(roll)


def joint_speeds(msg: Any, names: Sequence[str] = TRACK_JOINTS) -> tuple[float, float]:
    """Velocities of the two named joints of a ``sensor_msgs/JointState`` (NaN if absent)."""
    speeds = dict(zip(msg.name, msg.velocity, strict=False))  # velocity may be shorter
    return (float(speeds.get(names[0], math.nan)), float(speeds.get(names[1], math.nan)))
