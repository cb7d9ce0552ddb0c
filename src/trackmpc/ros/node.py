"""The trackmpc ROS 2 node: a lifecycle node running any registered controller at 10 Hz.

Lifecycle (``rclpy.lifecycle``, the standard ``<node>/change_state`` services):

* ``configure`` reads and validates the parameters (:mod:`trackmpc.ros.params`), builds the
  controller (:mod:`trackmpc.ros.control`), creates the subscriptions, publishers and the
  control timer; a bad parameter fails the transition with the reason in the log;
* ``inactive``: every control tick publishes a zero command (and diagnostics);
* ``activate``: every tick steps the controller; ``deactivate`` publishes a zero command at once
  and the ticks go on publishing zeros;
* ``cleanup`` destroys what configure made; ``shutdown`` (also on Ctrl-C / SIGTERM) publishes a
  zero command, finishes the MCAP log and destroys everything.

One control tick (timer of period ``vehicle.control_period_s``, 100 ms, on the node's clock:
wall time, or simulated time with ``use_sim_time``):

1. the latest inputs become a :class:`~trackmpc.interfaces.Measurement`
   (:mod:`trackmpc.ros.inputs`); a missing input is NaN, and the controller's own screen, dead
   reckoning and controlled stop handle it;
2. ``controller.step`` -- with the controller's own deadline accounting (``deadline_s``,
   default the period; a missed deadline falls back to the shifted plan, and is counted in
   the diagnostics);
3. watchdog: if an input has been missing for longer than ``watchdog_timeout_s`` the node
   commands a controlled stop itself (towards zero by at most one increment per tick,
   :func:`trackmpc.control.safety.stop_command`), whatever the controller answered;
4. every published command passes the one shaping rule (:func:`trackmpc.limits.enforce`)
   against the last published one, so a re-activation or a new reference never jumps by more
   than one increment; in normal running this leaves the controller's command unchanged;
5. publish the track speeds (``Float64MultiArray`` or two ``Float64``), the ``TwistStamped``, the
   predicted path (``Command.predicted_poses``) and the reference window (``nav_msgs/Path``),
   the diagnostics every ``diagnostics_period_s``, and the MCAP log row.

Lock-step simulation (``input_sync_timeout_s`` > 0, with ``use_sim_time``): after a tick the
node waits (up to that wall time) for a new message of every input, so each step uses the
sensor data of its own instant, as the in-process loop does; every tick then answers with
exactly one command (no extra zero at deactivate: the next answer is zero).
"""

from __future__ import annotations

import math
import time
from typing import Any, cast

import numpy as np
import rclpy
from rcl_interfaces.msg import SetParametersResult
from rclpy.clock import Clock, ClockType
from rclpy.lifecycle import LifecycleNode, LifecycleState, TransitionCallbackReturn

from trackmpc.control.safety import stop_command
from trackmpc.errors import InvalidParameterError
from trackmpc.interfaces import Command, Status
from trackmpc.limits import enforce
from trackmpc.logs import messages as msgs
from trackmpc.logs.mcap_io import McapLogWriter, step_diagnostics
from trackmpc.ros.control import NodeControl, node_control
from trackmpc.ros.convert import (
    LocalFrame,
    fix_quality,
    ideal_twist,
    position_sigma,
    reference_from_poses,
)
from trackmpc.ros.inputs import Channel, InputAssembler
from trackmpc.ros.messages import (
    command_qos,
    message_class,
    output_qos,
    reference_qos,
    sensor_qos,
    to_ros,
)
from trackmpc.ros.params import (
    AttitudeInput,
    CommandType,
    HeadingSource,
    NodeParams,
    PoseSource,
    TopicParams,
    check_changes,
    declare_parameters,
    read_parameters,
)
from trackmpc.ros.records import node_metadata, node_row, predicted_path, reference_window

__all__ = ["NODE_NAME", "TrackingNode"]

NODE_NAME = "trackmpc_node"
_TOPICS = "topics."
_SYNC_POLL_S = 0.005
_NODE_STATUS = "trackmpc: node"


class TrackingNode(LifecycleNode):
    """The lifecycle node (module docstring).

    Parameters
    ----------
    name : str
        Node name (``trackmpc_node``; a parameter file addresses it by this name).
    **kwargs
        Passed to ``rclpy.lifecycle.LifecycleNode`` (e.g. ``parameter_overrides``).
    """

    def __init__(self, name: str = NODE_NAME, **kwargs: Any) -> None:
        super().__init__(name, **kwargs)
        declare_parameters(self, NodeParams)
        declare_parameters(self, TopicParams, _TOPICS)
        self.add_on_set_parameters_callback(self._on_set_parameters)
        self.configure_error: str | None = None
        self._active = False
        self._reset_runtime()

    # -- state ------------------------------------------------------------------------------
    def _reset_runtime(self) -> None:
        self.params: NodeParams | None = None
        self.topics: TopicParams | None = None
        self.control: NodeControl | None = None
        self.controller: Any = None
        self._inputs: InputAssembler | None = None
        self._frame: LocalFrame | None = None
        self._subs: list[Any] = []
        self._pubs: dict[str, Any] = {}
        self._timers: list[Any] = []
        self._last_u = np.zeros(2)
        self._due: tuple[int, float] | None = None  # (tick time ns, wall time) of a pending step
        self._first_step_ns: int | None = None
        self._last_diagnostics_ns: int | None = None
        self._log: McapLogWriter | None = None
        self._last_row: dict[str, Any] | None = None
        self._counts = {
            "steps": 0,
            "deadline_misses": 0,
            "watchdog_stops": 0,
            "overruns": 0,
            "references": 0,
        }
        self._callback_ms = 0.0
        self._waiting = "not configured"
        self._watchdog = False

    def _now_ns(self) -> int:
        return int(self.get_clock().now().nanoseconds)

    @property
    def state_label(self) -> str:
        """What the node is doing: ``active``, ``inactive`` or why it waits."""
        if self.params is None:
            return "unconfigured"
        if not self._active:
            return "inactive"
        return self._waiting or "active"

    # -- parameters ------------------------------------------------------------------------
    def _declared(self, cls: type, prefix: str) -> Any:
        """The current parameter values as ``cls`` (the defaults if they do not validate)."""
        try:
            return read_parameters(self, cls, prefix)
        except InvalidParameterError:
            return cls()

    def _on_set_parameters(self, parameters: list[Any]) -> SetParametersResult:
        """Validate a change at once (it takes effect at the next configure)."""
        changes = {p.name: p.value for p in parameters}
        for cls, prefix in ((NodeParams, ""), (TopicParams, _TOPICS)):
            reason = check_changes(self._declared(cls, prefix), prefix, changes)
            if reason is not None:
                return SetParametersResult(successful=False, reason=reason)
        return SetParametersResult(successful=True)

    # -- lifecycle ---------------------------------------------------------------------------
    def on_configure(self, state: LifecycleState) -> TransitionCallbackReturn:
        try:
            self.params = read_parameters(self, NodeParams)
            self.topics = read_parameters(self, TopicParams, _TOPICS)
            self.control = node_control(self.params)
            if self.control.reference is not None:
                self.controller = self.control.build()
        except Exception as exc:  # any failure fails the transition, with why
            self.configure_error = str(exc).strip().splitlines()[0]
            self.get_logger().error(f"configure failed: {self.configure_error}")
            self._reset_runtime()
            return TransitionCallbackReturn.FAILURE
        self.configure_error = None
        self._frame = LocalFrame(
            self.topics.datum_latitude_deg,
            self.topics.datum_longitude_deg,
            self.topics.datum_altitude_m,
        )
        self._inputs = InputAssembler(self._channels(), self.params.input_timeout_s)
        self._create_publishers()
        self._create_subscriptions()
        self._timers.append(self.create_timer(self.control.period_s, self._on_tick))
        if self.params.input_sync_timeout_s > 0:
            self._timers.append(
                self.create_timer(
                    _SYNC_POLL_S, self._try_step, clock=Clock(clock_type=ClockType.STEADY_TIME)
                )
            )
        self._waiting = "waiting for a reference" if self.controller is None else ""
        if (
            self.control.prior is not None
            and self.controller is not None
            and getattr(self.controller, "estimator", None) is None
        ):
            self.get_logger().warning(
                f"controller {self.controller.name} has no slip "
                "estimator: the slip prior is not used (k = 0)"
            )
        self.get_logger().info(
            f"configured: controller {self.control.choice.name}, pose from "
            f"{self.params.pose_source.value}, period {self.control.period_s} s"
        )
        return TransitionCallbackReturn.SUCCESS

    def on_activate(self, state: LifecycleState) -> TransitionCallbackReturn:
        self._active = True
        self.get_logger().info("active: stepping the controller")
        return super().on_activate(state)

    def on_deactivate(self, state: LifecycleState) -> TransitionCallbackReturn:
        self._active = False
        if self.params is not None and self.params.input_sync_timeout_s == 0:
            self._publish_zero()
        self.get_logger().info("inactive: commanding zero")
        return super().on_deactivate(state)

    def on_cleanup(self, state: LifecycleState) -> TransitionCallbackReturn:
        self._teardown("cleanup")
        return TransitionCallbackReturn.SUCCESS

    def on_shutdown(self, state: LifecycleState) -> TransitionCallbackReturn:
        self._active = False
        self._publish_zero()
        self._teardown("shutdown")
        return TransitionCallbackReturn.SUCCESS

    def on_error(self, state: LifecycleState) -> TransitionCallbackReturn:
        self._active = False
        self._publish_zero()
        self._teardown("error")
        return TransitionCallbackReturn.SUCCESS

    def _teardown(self, reason: str) -> None:
        self._close_log(reason)
        for timer in self._timers:
            self.destroy_timer(timer)
        for sub in self._subs:
            self.destroy_subscription(sub)
        for pub in self._pubs.values():
            self.destroy_publisher(pub)
        self._reset_runtime()

    # -- the configured state: set by on_configure, read by what it created -----------------
    @property
    def _node_params(self) -> NodeParams:
        return cast(NodeParams, self.params)

    @property
    def _topic_params(self) -> TopicParams:
        return cast(TopicParams, self.topics)

    @property
    def _node_control(self) -> NodeControl:
        return cast(NodeControl, self.control)

    @property
    def _assembler(self) -> InputAssembler:
        return cast(InputAssembler, self._inputs)

    @property
    def _enu_frame(self) -> LocalFrame:
        return cast(LocalFrame, self._frame)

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
            self.controller = self._node_control.build(reference, self._last_u)
        except ValueError as exc:  # InvalidParameterError and the reference's own checks
            self.get_logger().error(f"reference path rejected: {exc}")
            return
        self._counts["references"] += 1
        self._waiting = ""
        self.get_logger().info(
            f"new reference: {n} poses, {reference.length_m:.1f} m, {reference.duration_s:.1f} s"
        )

    # -- the control tick --------------------------------------------------------------------
    def _on_tick(self) -> None:
        now = self._now_ns()
        if not self._active or self.controller is None:
            if self._active:
                self._waiting = "waiting for a reference"
            self._publish_zero(now)
            self._publish_diagnostics(now)
            return
        self._due = (now, time.monotonic())
        self._try_step()

    def _try_step(self) -> None:
        if self._due is None:
            return
        sync = self._node_params.input_sync_timeout_s
        if sync > 0 and not self._assembler.fresh() and time.monotonic() - self._due[1] < sync:
            return
        due, self._due = self._due[0], None
        if not self._assembler.ready():  # the controller starts with the first complete inputs
            self._waiting = "waiting for inputs"
            self._publish_zero(due)
            self._publish_diagnostics(due)
            return
        self._waiting = ""
        start = time.perf_counter()
        self._step(due)
        self._callback_ms = 1e3 * (time.perf_counter() - start)
        if self._callback_ms > 1e3 * self._node_control.period_s:
            self._counts["overruns"] += 1

    def _step(self, now_ns: int) -> None:
        assembled = self._assembler.assemble(now_ns)
        command = self.controller.step(assembled.measurement)
        self._counts["steps"] += 1
        self._counts["deadline_misses"] += int(command.deadline_missed)
        self._watchdog = assembled.missing_for_s > self._node_params.watchdog_timeout_s
        u = command.u
        if self._watchdog:
            u = stop_command(self._last_u, self._node_control.limits)
            self._counts["watchdog_stops"] += 1
            status = Status.STOPPED if np.all(u == 0.0) else Status.STOPPING
            command = _replace_u(command, u, status, "input_watchdog")
        u = enforce(u, self._last_u, self._node_control.limits)
        if not np.array_equal(u, command.u):
            command = _replace_u(command, u, command.status, "command_shaped")
        self._publish_command(u, now_ns)
        self._publish_paths(command, now_ns)
        self._record(now_ns, assembled, command)
        self._publish_diagnostics(now_ns)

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
        self.get_logger().info(f"MCAP log written to {path}")


def _replace_u(command: Command, u: np.ndarray, status: Status, fault: str) -> Command:
    from dataclasses import replace

    return replace(
        command,
        v_sl_mps=float(u[0]),
        v_sr_mps=float(u[1]),
        status=status,
        faults=tuple(command.faults) + (fault,),
    )


def spin_node(node: TrackingNode, autostart: bool | None = None) -> int:
    """Configure and activate ``node`` (if ``autostart``, default its parameter), spin it until
    Ctrl-C / SIGTERM, then shut it down (zero command, log written).  Returns an exit code: 2
    when the autostart configuration failed."""
    from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor

    start = node.get_parameter("autostart").value if autostart is None else autostart
    if start:
        if node.trigger_configure() != TransitionCallbackReturn.SUCCESS:
            return 2
        node.trigger_activate()
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    try:
        executor.spin()
    except (KeyboardInterrupt, ExternalShutdownException, SystemExit):
        pass
    finally:
        if rclpy.ok():
            node.trigger_shutdown()
        executor.shutdown()
        node.destroy_node()
    return 0
