"""The runtime state of the trackmpc ROS 2 node, shared by its parts.

:class:`NodeState` is the base of :class:`~trackmpc.integrations.ros.node.TrackingNode`: the state
that ``configure`` creates and ``cleanup`` / ``shutdown`` reset (the parameters, the controller, the
input assembler, the publishers, subscriptions and timers, the last command, the counters of the
diagnostics), the node's clock, its :attr:`~NodeState.state_label` and typed views of the configured
state.  The subscriptions are in :mod:`trackmpc.integrations.ros.node_inputs`, the publishers,
diagnostics and MCAP log in :mod:`trackmpc.integrations.ros.node_outputs`, the lifecycle and the
control tick in :mod:`trackmpc.integrations.ros.node`.
"""

from __future__ import annotations

from typing import Any, cast

import numpy as np
from rclpy.lifecycle import LifecycleNode

from trackmpc.integrations.ros.control import NodeControl
from trackmpc.integrations.ros.convert import LocalFrame
from trackmpc.integrations.ros.inputs import InputAssembler
from trackmpc.integrations.ros.params import NodeParams, TopicParams
from trackmpc.io.mcap import McapLogWriter

__all__ = ["NodeState"]


class NodeState(LifecycleNode):
    """The node's runtime state (module docstring); not a node to use on its own."""

    #: Whether the node is active (set by :class:`~trackmpc.integrations.ros.node.TrackingNode`).
    _active: bool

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
        self._speed_limit_mps: float | None = None  # the runtime limit (param, then topic)
        self._waiting = "not configured"
        self._watchdog = False

    def _apply_speed_limit(self) -> None:
        """Give the controller the runtime speed limit (one without set_speed_limit: logged)."""
        if self.controller is None:
            return
        setter = getattr(self.controller, "set_speed_limit", None)
        if setter is None:
            if self._speed_limit_mps is not None:
                self.get_logger().warning(
                    f"controller {self.controller.name} takes no speed limit: ignored"
                )
            return
        setter(self._speed_limit_mps)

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

    # -- the control tick --------------------------------------------------------------------
    def _try_step(self) -> None:
        """Step the controller if a tick is due
        (:class:`~trackmpc.integrations.ros.node.TrackingNode`)."""
        raise NotImplementedError
