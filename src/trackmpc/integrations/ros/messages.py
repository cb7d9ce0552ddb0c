"""rclpy message objects from the message dicts of :mod:`trackmpc.io.ros_messages`, and the QoS.

One layout per message: the nodes build the same dicts the MCAP writer encodes and fill them into
``rclpy`` message objects with :func:`to_ros`; received messages are read with the duck-typed
readers of :mod:`trackmpc.io.ros_messages`.

QoS (``rclpy.qos``), chosen so that the usual tools connect (a best-effort subscriber matches
any publisher; a reliable publisher matches any subscriber):

================== ============================================= =================================
what               profile                                       why
================== ============================================= =================================
sensor inputs      best effort, keep last 5, volatile             REP 2003 sensor data: a late
                   (``qos_profile_sensor_data``)                  sample is worth less than the next
commands           reliable, keep last 10, volatile               a set-point must not be dropped
outputs (paths,    reliable, keep last 10, volatile               RViz / Foxglove subscribe reliable
diagnostics)                                                      by default
reference Path in  reliable, keep last 1, volatile (or transient  a path is sent once; latched
                   local: ``reference_transient_local``)          paths need transient local
reference Path out reliable, keep last 1, transient local         the simulator's path, latched
(simulator)
/clock             rclpy's own (best effort, keep last 1)         as every ROS 2 simulator
================== ============================================= =================================
"""

from __future__ import annotations

import importlib
import re
from typing import Any

__all__ = [
    "command_qos",
    "latched_qos",
    "message_class",
    "output_qos",
    "reference_qos",
    "sensor_qos",
    "to_ros",
]

_SEQUENCE = re.compile(r"^sequence<([\w/]+)(?:, \d+)?>$|^([\w/]+)\[\d*\]$")


def message_class(type_name: str) -> type:
    """The rclpy class of ``"package/msg/Type"`` or ``"package/Type"``."""
    parts = type_name.split("/")
    package, name = parts[0], parts[-1]
    return getattr(importlib.import_module(f"{package}.msg"), name)


def to_ros(kind: type | str, data: dict[str, Any]) -> Any:
    """An rclpy message of ``kind`` (class or type name) with the fields of ``data`` (nested
    dicts for nested messages, lists of dicts for sequences of messages)."""
    cls: Any = message_class(kind) if isinstance(kind, str) else kind
    msg = cls()
    types = cls.get_fields_and_field_types()
    for key, value in data.items():
        if isinstance(value, dict):
            setattr(msg, key, to_ros(type(getattr(msg, key)), value))
        elif isinstance(value, list) and value and isinstance(value[0], dict):
            match = _SEQUENCE.match(types[key])
            item = message_class(next(g for g in match.groups() if g)) if match else None
            if item is None:
                raise TypeError(f"{cls.__name__}.{key} is not a sequence of messages")
            setattr(msg, key, [to_ros(item, v) for v in value])
        else:
            setattr(msg, key, value)
    return msg


def sensor_qos() -> Any:
    """Sensor inputs: best effort, keep last 5."""
    from rclpy.qos import qos_profile_sensor_data

    return qos_profile_sensor_data


def command_qos() -> Any:
    """Track-speed and twist commands: reliable, keep last 10."""
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

    return QoSProfile(
        depth=10, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.VOLATILE
    )


def output_qos() -> Any:
    """Predicted path, reference window, diagnostics, truth: reliable, keep last 10."""
    return command_qos()


def latched_qos() -> Any:
    """A message sent once and kept for late subscribers: reliable, transient local."""
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

    return QoSProfile(
        depth=1, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL
    )


def reference_qos(transient_local: bool) -> Any:
    """The node's reference Path subscription (module docstring)."""
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

    if transient_local:
        return latched_qos()
    return QoSProfile(
        depth=1, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.VOLATILE
    )
