"""The trackmpc ROS 2 node's inputs: its subscriptions and what their messages become.

:class:`NodeInputs` is the part of :class:`~trackmpc.integrations.ros.node.TrackingNode` that
subscribes to the configured sensor topics (odometry or NavSatFix with a heading, IMU, joint states;
QoS from
:mod:`trackmpc.integrations.ros.messages`) and puts each message's values into the input channels
of the
:class:`~trackmpc.integrations.ros.inputs.InputAssembler` (then tries the pending control step),
and that turns a ``nav_msgs/Path`` on the reference topic into the controller's reference (the first
one builds the controller, later ones update it with ``set_reference``, as Nav2's setPlan does).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from trackmpc.integrations.ros.convert import fix_quality, position_sigma, reference_from_poses
from trackmpc.integrations.ros.inputs import Channel
from trackmpc.integrations.ros.messages import message_class, reference_qos, sensor_qos
from trackmpc.integrations.ros.node_state import NodeState
from trackmpc.integrations.ros.params import AttitudeInput, HeadingSource, PoseSource
from trackmpc.io import ros_messages as msgs

__all__ = ["NodeInputs"]


class NodeInputs(NodeState):
    """The node's subscriptions and input callbacks (module docstring)."""

    # -- set-up ------------------------------------------------------------------------------
    def _channels(self) -> list[Channel]:
        p, t = self._node_params, self._topic_params
        channels = [Channel.POSE]
        if p.pose_source is PoseSource.NAVSATFIX:
            channels.append(Channel.HEADING)
        if p.attitude_source is AttitudeInput.IMU:
            channels.append(Channel.ATTITUDE)
        if t.joint_states is not None:
            channels.append(Channel.ENCODERS)
        return channels

    def _create_subscriptions(self) -> None:
        p, t, qos = self._node_params, self._topic_params, sensor_qos()
        subs = []
        if p.pose_source is PoseSource.ODOMETRY:
            subs.append(("nav_msgs/msg/Odometry", t.odometry, self._on_odometry, qos))
        else:
            subs.append(("sensor_msgs/msg/NavSatFix", t.fix, self._on_fix, qos))
            if p.heading_source is HeadingSource.TOPIC:
                subs.append(("std_msgs/msg/Float64", t.heading, self._on_heading, qos))
        needs_imu = p.attitude_source is AttitudeInput.IMU or (
            p.pose_source is PoseSource.NAVSATFIX and p.heading_source is HeadingSource.IMU
        )
        if needs_imu:
            subs.append(("sensor_msgs/msg/Imu", t.imu, self._on_imu, qos))
        if t.joint_states is not None:
            subs.append(("sensor_msgs/msg/JointState", t.joint_states, self._on_joints, qos))
        if t.speed_limit is not None:
            subs.append(("std_msgs/msg/Float64", t.speed_limit, self._on_speed_limit, qos))
        if p.reference_topic is not None:
            subs.append(
                (
                    "nav_msgs/msg/Path",
                    p.reference_topic,
                    self._on_path,
                    reference_qos(p.reference_transient_local),
                )
            )
        self._subs = [
            self.create_subscription(message_class(kind), topic, callback, profile)
            for kind, topic, callback, profile in subs
        ]

    # -- inputs ------------------------------------------------------------------------------
    def _put(self, channel: Channel, values: dict[str, Any], stamp_ns: int | None) -> None:
        if self._inputs is None:
            return
        self._inputs.put(channel, values, self._now_ns(), stamp_ns)
        self._try_step()

    def _on_odometry(self, msg: Any) -> None:
        x, y, z, yaw, pitch, roll = msgs.pose_of(msg.pose.pose)
        cov = msg.pose.covariance
        variance = 0.5 * (float(cov[0]) + float(cov[7]))
        values = {
            "x_m": x,
            "y_m": y,
            "z_m": z,
            "theta_rad": yaw,
            "position_sigma_m": math.sqrt(variance) if variance > 0 else math.nan,
        }
        if self._node_params.attitude_source is AttitudeInput.POSE:
            values.update(pitch_rad=pitch, roll_rad=roll)
        self._put(Channel.POSE, values, msgs.stamp_ns(msg))

    def _on_fix(self, msg: Any) -> None:
        sigma = position_sigma(msg.position_covariance_type, msg.position_covariance)
        quality = fix_quality(msg.status.status, sigma, self._node_params.rtk_fixed_max_sigma_m)
        x = y = z = math.nan
        if quality.value != "none" and math.isfinite(msg.latitude):
            x, y, z = self._enu_frame.to_enu(msg.latitude, msg.longitude, msg.altitude)
        self._put(
            Channel.POSE,
            {"x_m": x, "y_m": y, "z_m": z, "fix_quality": quality, "position_sigma_m": sigma},
            msgs.stamp_ns(msg),
        )

    def _on_heading(self, msg: Any) -> None:
        self._put(Channel.HEADING, {"theta_rad": float(msg.data)}, None)

    def _on_imu(self, msg: Any) -> None:
        yaw, pitch, roll = msgs.imu_orientation(msg)
        stamp = msgs.stamp_ns(msg)
        p = self._node_params
        if p.pose_source is PoseSource.NAVSATFIX and p.heading_source is HeadingSource.IMU:
            self._assembler.put(Channel.HEADING, {"theta_rad": yaw}, self._now_ns(), stamp)
        if p.attitude_source is AttitudeInput.IMU:
            self._assembler.put(
                Channel.ATTITUDE, {"pitch_rad": pitch, "roll_rad": roll}, self._now_ns(), stamp
            )
        self._try_step()

    def _on_joints(self, msg: Any) -> None:
        t = self._topic_params
        left, right = msgs.joint_speeds(msg, (t.left_joint, t.right_joint))
        scale = t.encoder_velocity_scale
        self._put(
            Channel.ENCODERS,
            {"v_sl_mps": left * scale, "v_sr_mps": right * scale},
            msgs.stamp_ns(msg),
        )

    def _on_speed_limit(self, msg: Any) -> None:
        value = float(msg.data)
        if not math.isfinite(value):
            self.get_logger().error(f"speed limit {value} rejected: it must be a finite m/s")
            return
        self._speed_limit_mps = value if value > 0.0 else None
        self._apply_speed_limit()
        shown = "lifted" if self._speed_limit_mps is None else f"{value:g} m/s"
        self.get_logger().info(f"speed limit {shown}")

    def _on_path(self, msg: Any) -> None:
        n = len(msg.poses)
        positions, orientations, stamps = np.zeros((n, 3)), np.zeros((n, 3)), np.zeros(n, int)
        for i, ps in enumerate(msg.poses):
            x, y, z, yaw, pitch, roll = msgs.pose_of(ps.pose)
            positions[i], orientations[i] = (x, y, z), (yaw, pitch, roll)
            stamps[i] = msgs.stamp_ns(ps)
        try:
            reference = reference_from_poses(
                positions, orientations, stamps, self._node_params.reference_speed_mps
            )
            if self.controller is None:  # the first path: the controller is built for it
                self.controller = self._node_control.build(reference, self._last_u)
                self._apply_speed_limit()
            else:  # a path update keeps the estimate, the command and the start-up state
                self.controller.set_reference(reference)
        except ValueError as exc:  # InvalidParameterError and the reference's own checks
            self.get_logger().error(f"reference path rejected: {exc}")
            return
        self._counts["references"] += 1
        self._waiting = ""
        self.get_logger().info(
            f"new reference: {n} poses, {reference.length_m:.1f} m, {reference.duration_s:.1f} s"
        )
