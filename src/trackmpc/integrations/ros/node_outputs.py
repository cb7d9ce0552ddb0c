"""The trackmpc ROS 2 node's outputs: what it publishes and records.

:class:`NodeOutputs` is the part of :class:`~trackmpc.integrations.ros.node.TrackingNode` that
creates the publishers (QoS from :mod:`trackmpc.integrations.ros.messages`) and publishes the track
speeds (``Float64MultiArray`` or two ``Float64``, every command remembered as the last one), the
``TwistStamped``, the predicted path and the reference window (``nav_msgs/Path``), the diagnostics
(the node's own status and the controller step's, every ``diagnostics_period_s``), and that writes
the MCAP log row by row and finishes it.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from trackmpc.integrations.ros.convert import ideal_twist
from trackmpc.integrations.ros.messages import command_qos, message_class, output_qos, to_ros
from trackmpc.integrations.ros.node_state import NodeState
from trackmpc.integrations.ros.params import CommandType
from trackmpc.integrations.ros.records import (
    node_metadata,
    node_row,
    predicted_path,
    reference_window,
)
from trackmpc.interfaces import Command
from trackmpc.io import ros_messages as msgs
from trackmpc.io.mcap import McapLogWriter, step_diagnostics

__all__ = ["NodeOutputs"]

_NODE_STATUS = "trackmpc: node"


class NodeOutputs(NodeState):
    """The node's publishers, diagnostics and MCAP log (module docstring)."""

    #: The last MCAP log the node finished and the reference it tracked (set by the node).
    closed_log: tuple[Path, Any] | None

    # -- set-up ------------------------------------------------------------------------------
    def _create_publishers(self) -> None:
        t = self._topic_params
        cmd, out = command_qos(), output_qos()
        if t.command_type is CommandType.ARRAY:
            self._pubs["command"] = self.create_publisher(
                message_class("std_msgs/msg/Float64MultiArray"), t.command, cmd
            )
        else:
            self._pubs["left"] = self.create_publisher(
                message_class("std_msgs/msg/Float64"), t.left_command, cmd
            )
            self._pubs["right"] = self.create_publisher(
                message_class("std_msgs/msg/Float64"), t.right_command, cmd
            )
        if t.twist is not None:
            self._pubs["twist"] = self.create_publisher(
                message_class("geometry_msgs/msg/TwistStamped"), t.twist, cmd
            )
        path = message_class("nav_msgs/msg/Path")
        self._pubs["predicted"] = self.create_publisher(path, t.predicted_path, out)
        self._pubs["window"] = self.create_publisher(path, t.reference_path, out)
        self._pubs["diagnostics"] = self.create_publisher(
            message_class("diagnostic_msgs/msg/DiagnosticArray"), t.diagnostics, out
        )

    # -- outputs -----------------------------------------------------------------------------
    def _publish_command(self, u: np.ndarray, now_ns: int | None = None) -> None:
        self._last_u = np.asarray(u, dtype=float)
        if not self._pubs:
            return
        v_sl, v_sr = float(u[0]), float(u[1])
        if "command" in self._pubs:
            self._pubs["command"].publish(
                to_ros(
                    "std_msgs/msg/Float64MultiArray",
                    msgs.float64_array(("v_sl_mps", "v_sr_mps"), [v_sl, v_sr]),
                )
            )
        else:
            self._pubs["left"].publish(to_ros("std_msgs/msg/Float64", msgs.float64(v_sl)))
            self._pubs["right"].publish(to_ros("std_msgs/msg/Float64", msgs.float64(v_sr)))
        if "twist" in self._pubs:
            gauge = self._node_control.context.vehicle.track_gauge_m
            v_x, omega = ideal_twist(v_sl, v_sr, gauge)
            stamp = self._now_ns() if now_ns is None else now_ns
            self._pubs["twist"].publish(
                to_ros(
                    "geometry_msgs/msg/TwistStamped",
                    msgs.twist_stamped(stamp, v_x, omega, frame=self._topic_params.base_frame),
                )
            )

    def _publish_zero(self, now_ns: int | None = None) -> None:
        self._publish_command(np.zeros(2), now_ns)

    def _publish_paths(self, command: Command, now_ns: int) -> None:
        frame, period = self._topic_params.map_frame, self._node_control.period_s
        self._pubs["predicted"].publish(
            to_ros("nav_msgs/msg/Path", predicted_path(command, now_ns, period, frame))
        )
        self._pubs["window"].publish(
            to_ros(
                "nav_msgs/msg/Path",
                reference_window(
                    self.controller.reference,
                    command.reference_time_s,
                    self._node_params.reference_window_steps,
                    now_ns,
                    period,
                    frame,
                ),
            )
        )

    def _node_status(self, now_ns: int) -> dict[str, Any]:
        ages = self._inputs.ages_s(now_ns) if self._inputs is not None else {}
        values: dict[str, Any] = {
            "state": self.state_label,
            "watchdog": self._watchdog,
            **self._counts,
            "callback_ms": self._callback_ms,
            **{f"age_{k}_s": v for k, v in ages.items()},
        }
        level = (
            msgs.DIAGNOSTIC_ERROR
            if self._watchdog
            else (msgs.DIAGNOSTIC_OK if self.state_label == "active" else msgs.DIAGNOSTIC_WARN)
        )
        return msgs.diagnostic_status(_NODE_STATUS, level, self.state_label, values)

    def _publish_diagnostics(self, now_ns: int) -> None:
        if "diagnostics" not in self._pubs:
            return
        period_ns = int(round(self._node_params.diagnostics_period_s * 1e9))
        if self._last_diagnostics_ns is not None and now_ns - self._last_diagnostics_ns < period_ns:
            return
        self._last_diagnostics_ns = now_ns
        statuses = [self._node_status(now_ns)]
        if self._last_row is not None and self._active:
            statuses += step_diagnostics(now_ns, self._last_row, False)["status"]
        self._pubs["diagnostics"].publish(
            to_ros("diagnostic_msgs/msg/DiagnosticArray", msgs.diagnostic_array(now_ns, statuses))
        )

    # -- the MCAP log ------------------------------------------------------------------------
    def _record(self, now_ns: int, assembled: Any, command: Command) -> None:
        if self._first_step_ns is None:
            self._first_step_ns = now_ns
        t_s = (now_ns - self._first_step_ns) * 1e-9
        self._last_row = node_row(t_s, assembled.measurement, self.controller.reference, command)
        mcap = self._node_params.mcap
        if mcap is None:
            return
        if self._log is None:
            self._log = McapLogWriter(mcap, with_truth=False, start_time_ns=self._first_step_ns)
        self._log.write_row(self._last_row)

    def _close_log(self, reason: str) -> None:
        if self._log is None:
            return
        meta = node_metadata(self.control, self.controller, reason, self._log.steps)
        path = self._log.close(meta)
        self._log = None
        if self.controller is not None:  # what `trackmpc ros-node` summarises after a stop
            self.closed_log = (path, self.controller.reference)
        self.get_logger().info(f"MCAP log written to {path}")
