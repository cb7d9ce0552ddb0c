"""The simulator node: a scenario's plant, sensors and actuators behind the node's topics.

:class:`SimulatorNode` wraps :class:`trackmpc.sim.world.SimulatedVehicle` (the same object the
in-process loop runs).  Every control period of simulated time t_k = k Ts it publishes
``/clock`` = ``T0 + t_k`` (``T0`` = 1 s: ROS time 0 means "no clock yet") and the sensor
messages stamped at that time (measured odometry, ``NavSatFix`` in WGS-84 at the datum, heading,
IMU, encoder track speeds in m/s, and the truth), takes the node's command (in lock-step the next
one, otherwise the latest) and drives the actuators and plant with it for one period.

The run's log is the in-process :class:`~trackmpc.io.runlog.RunLog`, so
:func:`trackmpc.sim.metrics.compute_metrics` gives the same indicators; it can be written as MCAP
(the topics of ``simulate --mcap``) and Parquet.  The ``sensors_enabled`` parameter stops the
sensor messages at run time (the node's watchdog test).
"""

from __future__ import annotations

import math
import signal
import threading
import time
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np
from rcl_interfaces.msg import SetParametersResult
from rclpy.node import Node

from trackmpc.integrations.ros.convert import NAVSAT_STATUS, LocalFrame, ideal_twist
from trackmpc.integrations.ros.messages import (
    command_qos,
    latched_qos,
    message_class,
    output_qos,
    sensor_qos,
    to_ros,
)
from trackmpc.integrations.ros.params import (
    CommandType,
    SimParams,
    TopicParams,
    check_changes,
    declare_parameters,
    read_parameters,
)
from trackmpc.integrations.ros.records import sim_metadata, sim_row
from trackmpc.interfaces import FixQuality, Measurement
from trackmpc.io import ros_messages as msgs
from trackmpc.io.mcap import McapLogWriter
from trackmpc.io.runlog import RunLog
from trackmpc.sim.metrics import RunMetrics, compute_metrics
from trackmpc.sim.world import SimulatedVehicle

__all__ = ["SIM_NODE_NAME", "T0_NS", "SimRun", "SimulatorNode"]

SIM_NODE_NAME = "trackmpc_sim"
#: Simulated time of t = 0 on /clock and in the stamps (ns).
T0_NS = 1_000_000_000
_TOPICS = "topics."
_ACTIVE = 3  # lifecycle_msgs/State.PRIMARY_STATE_ACTIVE
_MATCH_GRACE_S = 0.5
_POLL_S = 0.2


@dataclass(frozen=True)
class SimRun:
    """What a simulator run produced.

    Attributes
    ----------
    log : RunLog
    metrics : RunMetrics
    lockstep_timeouts : int
        Ticks whose command did not arrive within ``lockstep_timeout_s``.
    events : list of dict
        ``{"t_s": ..., "sensors_enabled": ...}`` for every change of the sensors.
    wall_s : float
        Wall time of the ticks (s).
    """

    log: RunLog
    metrics: RunMetrics
    lockstep_timeouts: int
    events: list[dict[str, Any]] = field(default_factory=list)
    wall_s: float = 0.0

    def summary(self) -> dict[str, Any]:
        """JSON-ready: metrics, steps, timeouts, events, wall time."""
        return {
            "scenario": self.log.metadata.get("scenario"),
            "seed": self.log.metadata.get("seed"),
            "metrics": self.metrics.to_dict(),
            "lockstep_timeouts": self.lockstep_timeouts,
            "events": self.events,
            "wall_s": self.wall_s,
        }


class SimulatorNode(Node):
    """The simulator node (module docstring).

    Parameters
    ----------
    name : str
        Node name (``trackmpc_sim``).
    **kwargs
        Passed to ``rclpy.node.Node`` (e.g. ``parameter_overrides``).
    """

    def __init__(self, name: str = SIM_NODE_NAME, **kwargs: Any) -> None:
        from trackmpc.scenario.run import prepare

        super().__init__(name, **kwargs)
        declare_parameters(self, SimParams)
        declare_parameters(self, TopicParams, _TOPICS)
        self.params: SimParams = read_parameters(self, SimParams)
        self.topics: TopicParams = read_parameters(self, TopicParams, _TOPICS)
        self.add_on_set_parameters_callback(self._on_set_parameters)
        p, t = self.params, self.topics
        _, self.setup = prepare(
            p.scenario, seed=None if p.seed < 0 else p.seed, duration_s=p.duration_s or None
        )
        self._frame = LocalFrame(t.datum_latitude_deg, t.datum_longitude_deg, t.datum_altitude_m)
        self._sensors_enabled = p.sensors_enabled
        self._u = np.zeros(2)
        self._received = 0
        self._pending: dict[str, float] = {}
        qos = sensor_qos()
        self._pubs = {
            "odometry": self.create_publisher(
                message_class("nav_msgs/msg/Odometry"), t.odometry, qos
            ),
            "fix": self.create_publisher(message_class("sensor_msgs/msg/NavSatFix"), t.fix, qos),
            "heading": self.create_publisher(message_class("std_msgs/msg/Float64"), t.heading, qos),
            "imu": self.create_publisher(message_class("sensor_msgs/msg/Imu"), t.imu, qos),
            "truth": self.create_publisher(
                message_class("nav_msgs/msg/Odometry"), t.truth, output_qos()
            ),
        }
        if t.joint_states is not None:
            self._pubs["joints"] = self.create_publisher(
                message_class("sensor_msgs/msg/JointState"), t.joint_states, qos
            )
        if p.publish_clock:
            from rclpy.qos import QoSProfile

            self._pubs["clock"] = self.create_publisher(
                message_class("rosgraph_msgs/msg/Clock"), "/clock", QoSProfile(depth=10)
            )
        if p.publish_reference is not None:
            self._pubs["reference"] = self.create_publisher(
                message_class("nav_msgs/msg/Path"), p.publish_reference, latched_qos()
            )
        self._subs = self._command_subscriptions()
        self._publish_reference()  # latched: a node started later gets it too

    # -- commands in ---------------------------------------------------------------------------
    def _command_subscriptions(self) -> list[Any]:
        t, qos = self.topics, command_qos()
        if t.command_type is CommandType.ARRAY:
            return [
                self.create_subscription(
                    message_class("std_msgs/msg/Float64MultiArray"),
                    t.command,
                    self._on_command,
                    qos,
                )
            ]
        f64 = message_class("std_msgs/msg/Float64")

        def on_left(m: Any) -> None:
            self._on_track("left", m.data)

        def on_right(m: Any) -> None:
            self._on_track("right", m.data)

        return [
            self.create_subscription(f64, t.left_command, on_left, qos),
            self.create_subscription(f64, t.right_command, on_right, qos),
        ]

    def _on_command(self, msg: Any) -> None:
        data = list(msg.data)
        if len(data) >= 2:
            self._u = np.array(data[:2], dtype=float)
            self._received += 1

    def _on_track(self, side: str, value: float) -> None:
        self._pending[side] = float(value)
        if len(self._pending) == 2:
            self._u = np.array([self._pending["left"], self._pending["right"]])
            self._pending = {}
            self._received += 1

    def _on_set_parameters(self, parameters: list[Any]) -> SetParametersResult:
        changes = {q.name: q.value for q in parameters}
        for current, prefix in ((self.params, ""), (self.topics, _TOPICS)):
            reason = check_changes(current, prefix, changes)
            if reason is not None:
                return SetParametersResult(successful=False, reason=reason)
        if "sensors_enabled" in changes:
            self._sensors_enabled = bool(changes["sensors_enabled"])
        return SetParametersResult(successful=True)

    # -- sensors out -----------------------------------------------------------------------------
    def _publish_sensors(self, m: Measurement, tick_ns: int) -> None:
        t = self.topics
        ns = T0_NS + round(m.t_s * 1e9) if math.isfinite(m.t_s) else tick_ns
        sigma = self.setup.sensors.position_sigma_m
        v_x, omega = ideal_twist(m.v_sl_mps, m.v_sr_mps, self.setup.vehicle.track_gauge_m)
        pose = msgs.pose(m.x_m, m.y_m, m.z_m, m.theta_rad, m.pitch_rad, m.roll_rad)
        self._pubs["odometry"].publish(
            to_ros(
                "nav_msgs/msg/Odometry",
                msgs.odometry(
                    ns,
                    pose,
                    v_x,
                    0.0,
                    omega,
                    frame=t.map_frame,
                    child_frame=t.base_frame,
                    position_sigma_m=sigma,
                ),
            )
        )
        lat, lon, alt = self._frame.to_geodetic(m.x_m, m.y_m, m.z_m)
        quality = m.fix_quality if math.isfinite(m.x_m) else FixQuality.NONE
        self._pubs["fix"].publish(
            to_ros(
                "sensor_msgs/msg/NavSatFix",
                msgs.navsatfix(
                    ns, lat, lon, alt, NAVSAT_STATUS[quality], sigma, frame=t.base_frame
                ),
            )
        )
        self._pubs["heading"].publish(to_ros("std_msgs/msg/Float64", msgs.float64(m.theta_rad)))
        self._pubs["imu"].publish(
            to_ros(
                "sensor_msgs/msg/Imu",
                msgs.imu(ns, m.pitch_rad, m.roll_rad, m.theta_rad, frame=t.base_frame),
            )
        )
        if "joints" in self._pubs:
            scale = t.encoder_velocity_scale
            self._pubs["joints"].publish(
                to_ros(
                    "sensor_msgs/msg/JointState",
                    msgs.joint_state(
                        ns,
                        m.v_sl_mps / scale,
                        m.v_sr_mps / scale,
                        names=(t.left_joint, t.right_joint),
                        frame=t.base_frame,
                    ),
                )
            )

    def _publish_truth(self, world: SimulatedVehicle, tick_ns: int) -> None:
        s = world.state
        self._pubs["truth"].publish(
            to_ros(
                "nav_msgs/msg/Odometry",
                msgs.odometry(
                    tick_ns,
                    msgs.pose(s.x_m, s.y_m, s.z_m, s.theta_rad, s.pitch_rad, s.roll_rad),
                    s.v_x_mps,
                    s.v_y_mps,
                    s.omega_radps,
                    frame=self.topics.map_frame,
                    child_frame=self.topics.base_frame,
                ),
            )
        )

    def _publish_reference(self) -> None:
        if "reference" not in self._pubs:
            return
        ref = self.setup.reference
        xy, z, t = ref.points, ref.z_m, ref.t_s
        theta, pitch, roll = ref.theta_rad, ref.pitch_rad, ref.roll_rad
        poses = [
            (
                T0_NS + round((t[i] - ref.start_time_s) * 1e9),
                msgs.pose(
                    float(xy[i, 0]),
                    float(xy[i, 1]),
                    float(z[i]),
                    float(theta[i]),
                    float(pitch[i]),
                    float(roll[i]),
                ),
            )
            for i in range(len(ref))
        ]
        self._pubs["reference"].publish(
            to_ros("nav_msgs/msg/Path", msgs.path(T0_NS, poses, frame=self.topics.map_frame))
        )

    # -- the loop ------------------------------------------------------------------------------
    def _spin_until(self, done: Any, timeout_s: float) -> bool:
        import rclpy

        end = time.monotonic() + timeout_s
        while not done():
            remaining = end - time.monotonic()
            if remaining <= 0:
                return False
            rclpy.spin_once(self, timeout_sec=min(remaining, 0.01))
        return True

    # shadows rclpy's Node.wait_for_node(name, timeout) (rclpy >= Jazzy) on purpose: the
    # simulator's own wait, with the node named by its parameters; callers use this signature
    def wait_for_node(self, timeout_s: float = math.inf) -> bool:  # type: ignore[override]
        """Wait until ``wait_for_node`` is active and its endpoints matched (module docstring)."""
        name = self.params.wait_for_node
        if name is None:
            return True
        from lifecycle_msgs.srv import GetState

        client = self.create_client(GetState, f"{name.rstrip('/')}/get_state")
        end = time.monotonic() + timeout_s
        self.get_logger().info(f"waiting for {name} to be active")
        try:
            while time.monotonic() < end:
                if client.wait_for_service(timeout_sec=_POLL_S):
                    future = client.call_async(GetState.Request())
                    self._spin_until(future.done, 2.0)
                    result = future.result() if future.done() else None
                    if (
                        result is not None
                        and result.current_state.id == _ACTIVE
                        and self._matched()
                    ):
                        self._spin_until(lambda: False, _MATCH_GRACE_S)
                        return True
                self._spin_until(lambda: False, _POLL_S)
            return False
        finally:
            self.destroy_client(client)

    def _matched(self) -> bool:
        commands = all(s.get_publisher_count() > 0 for s in self._subs)
        clock = "clock" not in self._pubs or self._pubs["clock"].get_subscription_count() > 0
        sensors = any(
            self._pubs[k].get_subscription_count() > 0 for k in ("odometry", "fix", "imu")
        )
        return commands and clock and sensors

    def run(self) -> SimRun:
        """Simulate the scenario's duration (module docstring) and return the run.

        Ctrl-C or SIGTERM ends the run early, between two steps (called from the main thread,
        the signals only set a flag while the run lasts, so that no log record is cut in half;
        elsewhere a KeyboardInterrupt does the same): the MCAP and run logs are finished with
        the steps simulated so far and the run's ``end_reason`` is ``"interrupted"``.  Before
        the first step a KeyboardInterrupt propagates, and no file is left.
        """
        setup, p = self.setup, self.params
        period = setup.period_s
        n_steps = int(math.floor(setup.duration_s / period + 1e-9))
        world = SimulatedVehicle(setup)
        log = McapLogWriter(p.mcap, with_truth=True) if p.mcap is not None else None
        rows: list[dict[str, Any]] = []
        events: list[dict[str, Any]] = []
        self._lockstep_timeouts = 0
        self._stop_requested = False
        start = time.monotonic()
        try:
            with self._stop_on_signals():
                end_reason = self._steps(world, log, rows, events, n_steps)
            if not rows and end_reason == "interrupted":
                raise KeyboardInterrupt
        except KeyboardInterrupt:  # finish the log with what was simulated
            end_reason = "interrupted"
            if not rows:
                if log is not None:
                    log.abort()
                raise
        timeouts = self._lockstep_timeouts
        wall = time.monotonic() - start
        meta = sim_metadata(setup, f"ros:{self.topics.command}", end_reason, len(rows), events)
        run_log = RunLog.from_rows(rows, meta)
        if log is not None:
            log.close(meta)
        if p.log is not None:
            run_log.save(p.log)
        return SimRun(
            log=run_log,
            metrics=compute_metrics(run_log, setup.reference),
            lockstep_timeouts=timeouts,
            events=events,
            wall_s=wall,
        )

    @contextmanager
    def _stop_on_signals(self) -> Iterator[None]:
        """While the run lasts, SIGINT and SIGTERM request a stop at the next step (main thread
        only: signal handlers cannot be set elsewhere)."""
        if threading.current_thread() is not threading.main_thread():
            yield
            return

        def request_stop(signum: int, frame: Any) -> None:
            self._stop_requested = True

        previous = {
            sig: signal.signal(sig, request_stop) for sig in (signal.SIGINT, signal.SIGTERM)
        }
        try:
            yield
        finally:
            for sig, handler in previous.items():
                signal.signal(sig, handler)

    def _steps(
        self,
        world: SimulatedVehicle,
        log: McapLogWriter | None,
        rows: list[dict[str, Any]],
        events: list[dict[str, Any]],
        n_steps: int,
    ) -> str:
        """The simulation loop: appends a row per step to ``rows`` (kept on an interrupt) and
        returns the end reason ("completed", or the plant's failure)."""
        setup, p = self.setup, self.params
        period = setup.period_s
        enabled = None
        for k in range(n_steps):
            if self._stop_requested:
                return "interrupted"
            t = k * period
            tick_ns = T0_NS + round(t * 1e9)
            tick_start = time.monotonic()
            speeds = world.track_speeds_mps
            measurement = world.measure(t, period)
            if self._sensors_enabled != enabled:
                enabled = self._sensors_enabled
                events.append({"t_s": t, "sensors_enabled": enabled})
            before = self._received
            # the clock first: the node then stamps the sensor messages' receipt with t_k
            if "clock" in self._pubs:
                self._pubs["clock"].publish(to_ros("rosgraph_msgs/msg/Clock", msgs.clock(tick_ns)))
            if enabled:
                self._publish_sensors(measurement, tick_ns)
            else:
                measurement = _silent(measurement)
            self._publish_truth(world, tick_ns)
            if p.lockstep and not self._spin_until(
                lambda n=before: self._received > n, p.lockstep_timeout_s
            ):
                self._lockstep_timeouts += 1
            if p.realtime_factor > 0:
                self._spin_until(
                    lambda: False, tick_start + period / p.realtime_factor - time.monotonic()
                )
            u = self._u.copy()
            row = sim_row(t, world.state, speeds, world.icr, measurement, setup.reference, u)
            rows.append(row)
            if log is not None:
                log.write_row(row)
            failure = world.advance(u, period)
            if failure:
                return failure
        return "completed"


def _silent(m: Measurement) -> Measurement:
    """What the node received of a measurement the sensors did not publish: nothing."""
    nan = math.nan
    return replace(
        m,
        x_m=nan,
        y_m=nan,
        z_m=nan,
        theta_rad=nan,
        pitch_rad=nan,
        roll_rad=nan,
        v_sl_mps=nan,
        v_sr_mps=nan,
        fix_quality=FixQuality.NONE,
    )
