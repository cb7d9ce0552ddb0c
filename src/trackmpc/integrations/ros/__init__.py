"""ROS 2 integration (optional extra ``ros``): the node, the simulator node and their parts.

* :mod:`~trackmpc.integrations.ros.node` -- the lifecycle node
  :class:`~trackmpc.integrations.ros.node.TrackingNode` (``trackmpc ros-node``) that runs any
  registered controller at 10 Hz, with its parts ``node_state``, ``node_inputs`` and
  ``node_outputs`` (the runtime state, the subscriptions, the publishers, diagnostics and MCAP log);
* :mod:`~trackmpc.integrations.ros.sim_node` --
  :class:`~trackmpc.integrations.ros.sim_node.SimulatorNode` (``trackmpc ros-sim``): a scenario's
  plant, sensors and actuators behind the same topics;
* :mod:`~trackmpc.integrations.ros.params` -- both nodes' parameters (with descriptions, ranges);
* ``inputs``, ``convert``, ``control``, ``records``, ``messages`` -- inputs to a Measurement,
  conversions (WGS-84 datum, fix quality, Path to Reference), the controller set-up, log rows,
  rclpy messages and QoS; ``env`` -- the process environment that keeps DDS traffic local.

Only the modules that talk to ROS (``node`` and its ``node_*`` parts, ``sim_node``,
``messages``) import ``rclpy``; this package and the others import without it.  Everything here
that starts a ROS 2 node keeps DDS traffic on this machine by default: see
:func:`trackmpc.integrations.ros.env.ros_environment`.  The user guide is ``docs/ros.md``.
"""

from trackmpc.integrations.ros.env import (
    FASTDDS_PROFILE_NAME,
    fastdds_profile_path,
    rclpy_available,
    ros_environment,
)
from trackmpc.integrations.ros.params import NodeParams, SimParams, TopicParams

__all__ = [
    "FASTDDS_PROFILE_NAME",
    "NodeParams",
    "SimParams",
    "TopicParams",
    "fastdds_profile_path",
    "rclpy_available",
    "ros_environment",
]
