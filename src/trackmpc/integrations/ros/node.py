"""The trackmpc ROS 2 node: a lifecycle node running any registered controller at 10 Hz.

:class:`TrackingNode` follows the ``rclpy.lifecycle`` states: ``configure`` validates the
parameters (:mod:`trackmpc.integrations.ros.params`) and builds the controller, subscriptions,
publishers and control timer; while ``inactive`` every tick publishes a zero command, while
``active`` every tick steps the controller; ``shutdown`` publishes a zero command and finishes
the MCAP log.

One control tick (period ``vehicle.control_period_s``, 100 ms, on the node's clock): the latest
inputs become a :class:`~trackmpc.interfaces.Measurement` (a missing input is NaN), the
controller steps within its deadline, a watchdog commands a controlled stop when an input has
been missing for longer than ``watchdog_timeout_s``, the command passes
:func:`trackmpc.model.limits.enforce` against the last one published, and the track speeds (m/s),
twist, predicted path, reference window, diagnostics and MCAP log row are published.

This module holds the lifecycle, the parameter callback and the control tick; the runtime state,
the subscriptions and the publishers are in :mod:`~trackmpc.integrations.ros.node_state`,
:mod:`~trackmpc.integrations.ros.node_inputs` and :mod:`~trackmpc.integrations.ros.node_outputs`.
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any

import numpy as np
import rclpy
from rcl_interfaces.msg import SetParametersResult
from rclpy.clock import Clock, ClockType
from rclpy.lifecycle import LifecycleState, TransitionCallbackReturn

from trackmpc.control.supervisor.screen import stop_command
from trackmpc.errors import InvalidParameterError
from trackmpc.integrations.ros.control import node_control
from trackmpc.integrations.ros.convert import LocalFrame
from trackmpc.integrations.ros.inputs import InputAssembler
from trackmpc.integrations.ros.node_inputs import NodeInputs
from trackmpc.integrations.ros.node_outputs import NodeOutputs
from trackmpc.integrations.ros.params import (
    NodeParams,
    TopicParams,
    check_changes,
    declare_parameters,
    read_parameters,
)
from trackmpc.interfaces import Command, Status
from trackmpc.model.limits import enforce

__all__ = ["NODE_NAME", "TrackingNode"]

NODE_NAME = "trackmpc_node"
_TOPICS = "topics."
_SYNC_POLL_S = 0.005


class TrackingNode(NodeInputs, NodeOutputs):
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
        #: The last MCAP log the node finished and the reference it tracked (path, Reference);
        #: kept through shutdown, for `trackmpc ros-node`'s summary.
        self.closed_log: tuple[Path, Any] | None = None
        self._reset_runtime()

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
            self._speed_limit_mps = self.params.speed_limit_mps or None
            if self.control.reference is not None:
                self.controller = self.control.build()
                self._apply_speed_limit()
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
