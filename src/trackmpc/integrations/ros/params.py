"""The ROS 2 parameters of the trackmpc node and the simulator node, declared once.

Each node's parameters are a validated dataclass (:class:`NodeParams`, :class:`SimParams`, and
:class:`TopicParams` shared by both under the prefix ``topics.``).  :func:`declare_parameters`
turns the fields into ROS parameters with descriptions and ranges; :func:`read_parameters` and
:func:`check_changes` validate values through the dataclass, so a bad value is rejected with the
project's usual message.  A parameter file uses the standard ROS 2 layout (``/**`` applies to
both nodes; floats need a decimal point; an optional string is ``""`` when off)::

    /**:
      ros__parameters:
        topics:
          fix: /gnss/fix
    trackmpc_node:
      ros__parameters:
        scenario: paper-sim
        pose_source: navsatfix

The nodes read their parameters at ``configure``; a later change is validated at once and takes
effect at the next ``cleanup`` + ``configure``.
"""

from __future__ import annotations

import re
import sys
import types
from dataclasses import dataclass, fields, replace
from enum import Enum
from typing import Any

from trackmpc._validate import (
    FLAG,
    Choice,
    Integer,
    Maybe,
    Real,
    Text,
    Validated,
    constraint_of,
    param,
    reject,
)
from trackmpc.errors import InvalidParameterError

__all__ = [
    "AttitudeInput",
    "CommandType",
    "HeadingSource",
    "NodeParams",
    "PoseSource",
    "SimParams",
    "TopicParams",
    "check_changes",
    "declare_parameters",
    "field_descriptions",
    "read_parameters",
]

#: ROS 2 topic names: tokens of letters, digits and underscores separated by "/" (absolute or
#: relative; "~" for the node's namespace).
_TOPIC = re.compile(r"^(~/|/)?[A-Za-z_][A-Za-z0-9_]*(/[A-Za-z_][A-Za-z0-9_]*)*$")
_OFF = "not used"


class PoseSource(str, Enum):
    """Where the node's pose comes from."""

    ODOMETRY = "odometry"  # nav_msgs/Odometry of a localisation stack (map frame)
    NAVSATFIX = "navsatfix"  # sensor_msgs/NavSatFix of the receiver + a heading


class HeadingSource(str, Enum):
    """Where the heading comes from with a NavSatFix pose."""

    IMU = "imu"  # the yaw of the sensor_msgs/Imu orientation (an INS / dual-antenna receiver)
    TOPIC = "topic"  # std_msgs/Float64 on topics.heading: ENU yaw (rad, counter-clockwise)


class AttitudeInput(str, Enum):
    """Where roll and pitch come from."""

    IMU = "imu"  # the sensor_msgs/Imu orientation
    POSE = "pose"  # the Odometry orientation (a 3-D localisation output)


class CommandType(str, Enum):
    """How the track-speed set-points are published."""

    ARRAY = "array"  # std_msgs/Float64MultiArray [v_sl, v_sr] (m/s) on topics.command
    PER_TRACK = "per_track"  # std_msgs/Float64 on topics.left_command and topics.right_command


def _topic_check(owner: Validated) -> None:
    for f in fields(owner):  # type: ignore[arg-type]
        value = getattr(owner, f.name)
        if f.metadata.get("topic") and value is not None and not _TOPIC.match(value):
            reject(
                type(owner).__name__,
                f.name,
                value,
                "a ROS topic name (letters, digits, '_' separated by '/')",
            )


def _topic(default: str | None, optional: bool = False) -> Any:
    """A topic-name field (checked by :func:`_topic_check`); optional ones may be None (off)."""
    field_ = param(default, Maybe(Text(), _OFF) if optional else Text())
    field_.metadata = types.MappingProxyType({**field_.metadata, "topic": True})
    return field_


@dataclass(frozen=True, kw_only=True)
class TopicParams(Validated):
    """Topics, frames and units shared by the node and the simulator node (``topics.*``).

    Parameters
    ----------
    odometry : str
        nav_msgs/Odometry in (pose source ``odometry``): the pose of ``base_link`` in ``map``.
    fix : str
        sensor_msgs/NavSatFix in (pose source ``navsatfix``): WGS-84 position of the GNSS
        antenna (the controller's lever_arm_compensation moves it to the vehicle centre);
        status and covariance give the fix quality and accuracy.
    heading : str
        std_msgs/Float64 in (heading source ``topic``): ENU yaw (rad, counter-clockwise from east).
    imu : str
        sensor_msgs/Imu in: roll and pitch (and yaw with heading source ``imu``) as orientation.
    joint_states : str
        sensor_msgs/JointState in: track speeds from the sprocket encoders ("" = no encoders).
    left_joint : str
        JointState name of the left track.
    right_joint : str
        JointState name of the right track.
    encoder_velocity_scale : float
        Track speed (m/s) per unit of JointState velocity: 1 for m/s, the sprocket radius (m)
        for rad/s.
    command : str
        std_msgs/Float64MultiArray out (command type ``array``): [v_sl, v_sr] (m/s).
    left_command : str
        std_msgs/Float64 out (command type ``per_track``): left track speed (m/s).
    right_command : str
        std_msgs/Float64 out (command type ``per_track``): right track speed (m/s).
    command_type : CommandType
        ``array`` or ``per_track``.
    twist : str
        geometry_msgs/TwistStamped out for differential-drive bases ("" = off).
    speed_limit : str
        std_msgs/Float64 in: a runtime limit on the track speeds (m/s), as Nav2's speed limit;
        a value <= 0 lifts it ("" = no such topic).
    predicted_path : str
        nav_msgs/Path out: the controller's predicted poses, every control step.
    reference_path : str
        nav_msgs/Path out: the reference over the prediction window, every control step.
    diagnostics : str
        diagnostic_msgs/DiagnosticArray out.
    truth : str
        nav_msgs/Odometry out of the simulator node: the true pose (simulation only).
    map_frame : str
        The world frame (REP 105 ``map``: X east, Y north, Z up).
    base_frame : str
        The body frame (REP 105 ``base_link``: x forward, y left, z up).
    datum_latitude_deg : float
        Latitude of the local ENU origin for NavSatFix (deg, WGS-84); a point of the field.
    datum_longitude_deg : float
        Longitude of the local ENU origin (deg, WGS-84).
    datum_altitude_m : float
        Ellipsoidal height of the local ENU origin (m).
    """

    odometry: str = _topic("/odometry/filtered")
    fix: str = _topic("/gnss/fix")
    heading: str = _topic("/gnss/heading")
    imu: str = _topic("/imu/data")
    joint_states: str | None = _topic("/joint_states", optional=True)
    left_joint: str = param("left_track", Text())
    right_joint: str = param("right_track", Text())
    encoder_velocity_scale: float = param(1.0, Real(0.0, 10.0, low_open=True))
    command: str = _topic("/trackmpc/cmd")
    left_command: str = _topic("/trackmpc/cmd/left")
    right_command: str = _topic("/trackmpc/cmd/right")
    command_type: CommandType = param(CommandType.ARRAY, Choice(CommandType))
    twist: str | None = _topic("/cmd_vel", optional=True)
    speed_limit: str | None = _topic("/trackmpc/speed_limit", optional=True)
    predicted_path: str = _topic("/trackmpc/predicted_path")
    reference_path: str = _topic("/trackmpc/reference_path")
    diagnostics: str = _topic("/diagnostics")
    truth: str = _topic("/trackmpc/sim/truth")
    map_frame: str = param("map", Text())
    base_frame: str = param("base_link", Text())
    datum_latitude_deg: float = param(0.0, Real(-90.0, 90.0))
    datum_longitude_deg: float = param(0.0, Real(-180.0, 180.0))
    datum_altitude_m: float = param(0.0, Real(-1000.0, 10000.0))

    def __post_init__(self) -> None:
        super().__post_init__()
        _topic_check(self)


@dataclass(frozen=True, kw_only=True)
class NodeParams(Validated):
    """Parameters of the trackmpc node (``trackmpc ros-node``), besides ``topics.*``.

    Parameters
    ----------
    scenario : str
        Built-in scenario name or YAML path: vehicle, limits, controller and (unless
        reference_file or reference_topic is set) the reference ("" = nominal Table 1 vehicle,
        Table 2 limits, controller ``improved``).
    reference_file : str
        CSV of waypoints ``x, y[, z]`` (m, map frame) to track at reference_speed_mps ("" = none).
    reference_topic : str
        nav_msgs/Path in: the reference; each new path replaces the current one ("" = none).
    reference_speed_mps : float
        Speed along a reference without timing (waypoints, or a Path whose poses are not stamped).
    speed_limit_mps : float
        Runtime limit on the track speeds (m/s) from the start (0 = none); the speed_limit topic
        changes it while the node runs.
    reference_transient_local : bool
        Subscribe to the reference Path with transient-local durability (latched: a path
        published before the node started is received; the publisher must offer it too).
    controller : str
        Controller name (``trackmpc controllers``) or module:Class ("" = the scenario's).
    controller_params : str
        YAML mapping of the controller's parameters, e.g. "{deadline_s: 0.08}" ("" = none).
    slip_prior : str
        YAML slip prior from ``trackmpc identify``: the online estimator starts from its k.
    slip_prior_segment : str
        Use this labelled segment of the prior ("" = the overall fit).
    pose_source : PoseSource
        ``odometry`` (a localisation stack) or ``navsatfix`` (receiver + heading).
    heading_source : HeadingSource
        With navsatfix: ``imu`` (Imu orientation yaw) or ``topic`` (std_msgs/Float64).
    attitude_source : AttitudeInput
        Roll and pitch from the ``imu`` or from the odometry ``pose``.
    rtk_fixed_max_sigma_m : float
        A NavSatFix with GBAS (RTK) status and a 1-sigma accuracy up to this is an RTK fixed
        solution; above it, RTK float.
    reference_window_steps : int
        Samples of the published reference window (one per control period).
    input_timeout_s : float
        An input older than this is missing: the controller gets NaN for it (and dead-reckons).
    watchdog_timeout_s : float
        An input missing for longer than this makes the node command a controlled stop itself.
    input_sync_timeout_s : float
        0: each control tick uses the latest inputs.  > 0 (lock-step simulation): after a tick,
        wait up to this wall time for a new message of every input before stepping.
    diagnostics_period_s : float
        Period of the DiagnosticArray.
    autostart : bool
        Configure and activate at start (else wait for lifecycle transitions).
    mcap : str
        Write an MCAP log of every control step to this file ("" = no log).
    """

    scenario: str | None = param(None, Maybe(Text(), "nominal vehicle, no reference"))
    reference_file: str | None = param(None, Maybe(Text(), _OFF))
    reference_topic: str | None = _topic(None, optional=True)
    reference_speed_mps: float = param(0.4, Real(0.0, 3.0, low_open=True))
    speed_limit_mps: float = param(0.0, Real(0.0, 10.0))
    reference_transient_local: bool = param(False, FLAG)
    controller: str | None = param(None, Maybe(Text(), "the scenario's"))
    controller_params: str | None = param(None, Maybe(Text(), "none"))
    slip_prior: str | None = param(None, Maybe(Text(), _OFF))
    slip_prior_segment: str | None = param(None, Maybe(Text(), "the overall fit"))
    pose_source: PoseSource = param(PoseSource.ODOMETRY, Choice(PoseSource))
    heading_source: HeadingSource = param(HeadingSource.IMU, Choice(HeadingSource))
    attitude_source: AttitudeInput = param(AttitudeInput.IMU, Choice(AttitudeInput))
    rtk_fixed_max_sigma_m: float = param(0.05, Real(0.0, 10.0, low_open=True))
    reference_window_steps: int = param(20, Integer(1, 1000))
    input_timeout_s: float = param(0.3, Real(0.0, 10.0, low_open=True))
    watchdog_timeout_s: float = param(1.5, Real(0.0, 60.0, low_open=True))
    input_sync_timeout_s: float = param(0.0, Real(0.0, 10.0))
    diagnostics_period_s: float = param(0.5, Real(0.0, 1.0, low_open=True))
    autostart: bool = param(True, FLAG)
    mcap: str | None = param(None, Maybe(Text(), "no log"))

    def __post_init__(self) -> None:
        super().__post_init__()
        _topic_check(self)
        if (
            self.attitude_source is AttitudeInput.POSE
            and self.pose_source is not PoseSource.ODOMETRY
        ):
            reject(
                "NodeParams",
                "attitude_source",
                self.attitude_source.value,
                "imu with pose_source navsatfix (a NavSatFix carries no attitude)",
            )


@dataclass(frozen=True, kw_only=True)
class SimParams(Validated):
    """Parameters of the simulator node (``trackmpc ros-sim``), besides ``topics.*``.

    Parameters
    ----------
    scenario : str
        Built-in scenario name or YAML path: the plant, sensors, actuators and reference.
    seed : int
        Noise seed (-1 = the scenario's).
    duration_s : float
        Simulated time (s); 0 = the scenario's.
    realtime_factor : float
        Simulated seconds per wall second (1 = real time); 0 = as fast as the lock-step allows.
    lockstep : bool
        After each tick wait for the node's command before advancing (deterministic); else the
        plant advances at the paced rate with the latest command, as a vehicle would.
    lockstep_timeout_s : float
        Longest wall time to wait for a command in lock-step; then the last one is held.
    wait_for_node : str
        Name of the lifecycle node to wait for (active) before the first tick ("" = start at once).
    publish_clock : bool
        Publish /clock (simulated time) for nodes with use_sim_time.
    publish_reference : str
        Publish the scenario's reference as a timed nav_msgs/Path on this topic (transient local)
        ("" = off).
    sensors_enabled : bool
        Publish the sensor messages; set false at run time to stop them (watchdog tests).
    mcap : str
        Write an MCAP log (truth, sensors, commands) to this file ("" = no log).
    log : str
        Write the run log (Parquet or CSV by suffix) to this file ("" = no log).
    """

    scenario: str = param("paper-sim", Text())
    seed: int = param(-1, Integer(-1, 2**31 - 1))
    duration_s: float = param(0.0, Real(0.0, 86400.0))
    realtime_factor: float = param(1.0, Real(0.0, 1000.0))
    lockstep: bool = param(True, FLAG)
    lockstep_timeout_s: float = param(1.0, Real(0.0, 60.0, low_open=True))
    wait_for_node: str | None = param("/trackmpc_node", Maybe(Text(), "start at once"))
    publish_clock: bool = param(True, FLAG)
    publish_reference: str | None = _topic("/trackmpc/sim/reference", optional=True)
    sensors_enabled: bool = param(True, FLAG)
    mcap: str | None = param(None, Maybe(Text(), "no log"))
    log: str | None = param(None, Maybe(Text(), "no log"))

    def __post_init__(self) -> None:
        super().__post_init__()
        _topic_check(self)
        if not self.lockstep and self.realtime_factor == 0.0:
            reject(
                "SimParams",
                "realtime_factor",
                0.0,
                "> 0 without lockstep (nothing else would pace the simulation)",
            )


# -- the ROS edge --------------------------------------------------------------------------------
def field_descriptions(cls: type) -> dict[str, str]:
    """Field name -> its description, from the numpydoc ``Parameters`` section of ``cls``."""
    doc = (cls.__doc__ or "").splitlines()
    out: dict[str, str] = {}
    name = None
    for line in doc:
        stripped = line.strip()
        head = re.match(r"^(\w+) : ", stripped)
        if head and line.startswith("    ") and not line.startswith("        "):
            name = head.group(1)
            out[name] = ""
        elif name is not None and line.startswith("        "):
            out[name] = f"{out[name]} {stripped}".strip()
    return out


def _to_ros(value: Any) -> Any:
    if value is None:
        return ""
    if isinstance(value, Enum):
        return value.value
    return value


def _from_ros(cls: type, name: str, value: Any) -> Any:
    field_ = next(f for f in fields(cls) if f.name == name)
    if isinstance(constraint_of(field_), Maybe) and value == "":
        return None
    return value


def _range(constraint: Any) -> dict[str, Any]:
    """The descriptor's range fields for a Real or Integer constraint (ROS ranges are closed;
    an open bound is enforced by the dataclass check)."""
    from rcl_interfaces.msg import FloatingPointRange, IntegerRange

    if isinstance(constraint, Maybe):
        constraint = constraint.inner
    if isinstance(constraint, Real):
        lo = constraint.low if constraint.low is not None else -sys.float_info.max
        hi = constraint.high if constraint.high is not None else sys.float_info.max
        return {
            "floating_point_range": [
                FloatingPointRange(from_value=float(lo), to_value=float(hi), step=0.0)
            ]
        }
    if isinstance(constraint, Integer):
        lo = constraint.low if constraint.low is not None else -(2**63)
        hi = constraint.high if constraint.high is not None else 2**63 - 1
        return {"integer_range": [IntegerRange(from_value=int(lo), to_value=int(hi), step=1)]}
    return {}


def declare_parameters(node: Any, cls: type, prefix: str = "") -> None:
    """Declare every field of ``cls`` as a parameter ``prefix + name`` of ``node`` (an rclpy
    node), with its default, description and range; values given at start (a parameter file,
    ``-p name:=value``) override the defaults as usual in ROS."""
    from rcl_interfaces.msg import ParameterDescriptor

    defaults = cls()
    docs = field_descriptions(cls)
    for f in fields(cls):
        constraint = constraint_of(f)
        descriptor = ParameterDescriptor(
            name=prefix + f.name,
            description=docs.get(f.name, ""),
            additional_constraints=f"it must be {constraint.describe()}" if constraint else "",
            **_range(constraint),
        )
        node.declare_parameter(prefix + f.name, _to_ros(getattr(defaults, f.name)), descriptor)


def read_parameters(node: Any, cls: type, prefix: str = "") -> Any:
    """The validated ``cls`` instance of the node's current parameter values.

    Raises
    ------
    InvalidParameterError
        Naming the field and what is allowed.
    """
    values = {
        f.name: _from_ros(cls, f.name, node.get_parameter(prefix + f.name).value)
        for f in fields(cls)
    }
    return cls(**values)


def check_changes(current: Any, prefix: str, changes: dict[str, Any]) -> str | None:
    """Why ``changes`` (parameter name -> new ROS value) are not allowed for ``current`` (a
    params dataclass whose parameters carry ``prefix``), or None when they are."""
    cls = type(current)
    names = {f.name for f in fields(cls)}
    own = {
        name[len(prefix) :]: value
        for name, value in changes.items()
        if name.startswith(prefix) and name[len(prefix) :] in names
    }
    if not own:
        return None
    try:
        replace(current, **{k: _from_ros(cls, k, v) for k, v in own.items()})
    except InvalidParameterError as exc:
        return str(exc)
    return None
