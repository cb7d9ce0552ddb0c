"""The process environment under which a trackmpc ROS 2 node keeps its DDS traffic on this machine.

ROS 2 Jazzy (rclpy 7.1, rmw_fastrtps_cpp 8.4, Fast DDS 2.14) reads its network set-up from the
environment of the process that calls ``rclpy.init()``, so a node must be *started* with it; it
cannot be changed from inside once the middleware is loaded.  :func:`ros_environment` returns:

``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST``
    rmw_fastrtps removes the multicast discovery locators and discovers peers by unicast to
    127.0.0.1 only (it also adds a shared-memory transport).
``FASTRTPS_DEFAULT_PROFILES_FILE`` (and ``FASTDDS_DEFAULT_PROFILES_FILE``, the Fast DDS 3 name)
    the loopback profile shipped with this package (``fastdds_loopback.xml``): one UDPv4 transport
    whose interface white list holds only 127.0.0.1, built-in transports off.  Without it the
    receive sockets of a LOCALHOST participant bind to 0.0.0.0, i.e. they accept datagrams on
    every interface.
``RMW_IMPLEMENTATION=rmw_fastrtps_cpp``
    the profile is a Fast DDS file; another middleware would ignore it.
``ROS_DOMAIN_ID`` (optional)
    tests pick their own domain so that concurrent test runs on one machine do not cross-talk.

What was measured on the development machine (strace of bind/sendto, and /proc): with this
environment every receive socket of a node (metatraffic and user unicast, ports
7400 + 250 * domain + ...) binds to 127.0.0.1 and every datagram is sent to 127.0.0.1.  The
unwhitelisted UDPv4 transport that rmw_fastrtps adds in LOCALHOST mode still opens two send-only
sockets on ephemeral ports (bound to 0.0.0.0 and to the machine's interface address); its receive
sockets fail to bind because the loopback transport of the profile holds the ports, and it sends
only to the localhost peers.
"""

from __future__ import annotations

import importlib.util
import os
from collections.abc import Mapping
from importlib import resources
from pathlib import Path

from trackmpc.errors import InvalidParameterError

__all__ = ["FASTDDS_PROFILE_NAME", "fastdds_profile_path", "rclpy_available", "ros_environment"]

#: File name of the loopback-only Fast DDS profile inside this package.
FASTDDS_PROFILE_NAME = "fastdds_loopback.xml"


#: Largest ROS domain id whose ports stay below the Linux ephemeral range (REP/ROS 2 docs: 0-101).
_MAX_DOMAIN_ID = 101


def fastdds_profile_path() -> Path:
    """Path of the loopback-only Fast DDS profile shipped with trackmpc.

    Returns
    -------
    Path
        An existing file (the package must be installed from a source tree or a wheel that
        includes ``trackmpc/integrations/ros/*.xml`` as package data).
    """
    path = Path(str(resources.files("trackmpc.integrations.ros").joinpath(FASTDDS_PROFILE_NAME)))
    if not path.is_file():
        raise FileNotFoundError(f"the Fast DDS profile {path} is missing from the installation")
    return path


def ros_environment(
    domain_id: int | None = None, base: Mapping[str, str] | None = None
) -> dict[str, str]:
    """Environment variables that keep a ROS 2 node's DDS traffic on the loopback interface.

    Parameters
    ----------
    domain_id : int, optional
        ``ROS_DOMAIN_ID`` to set (0-101); None leaves it to ``base`` (ROS default 0).
    base : mapping, optional
        Environment to extend (default: a copy of ``os.environ``); pass ``{}`` to get only the
        variables this function sets.

    Returns
    -------
    dict of str to str
        ``base`` plus ``ROS_AUTOMATIC_DISCOVERY_RANGE``, ``FASTRTPS_DEFAULT_PROFILES_FILE``,
        ``FASTDDS_DEFAULT_PROFILES_FILE``, ``RMW_IMPLEMENTATION`` and, if given, ``ROS_DOMAIN_ID``;
        any ``ROS_LOCALHOST_ONLY`` (deprecated in Jazzy, and in conflict with the range) and
        ``ROS_STATIC_PEERS`` (peers off this machine) are removed.
    """
    env = dict(os.environ if base is None else base)
    profile = str(fastdds_profile_path())
    env.pop("ROS_LOCALHOST_ONLY", None)
    env.pop("ROS_STATIC_PEERS", None)
    env.update(
        {
            "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST",
            "FASTRTPS_DEFAULT_PROFILES_FILE": profile,
            "FASTDDS_DEFAULT_PROFILES_FILE": profile,
            "RMW_IMPLEMENTATION": "rmw_fastrtps_cpp",
        }
    )
    if domain_id is not None:
        if (
            isinstance(domain_id, bool)
            or not isinstance(domain_id, int)
            or not 0 <= domain_id <= _MAX_DOMAIN_ID
        ):
            raise InvalidParameterError(
                f"ros_environment.domain_id = {domain_id!r} is not allowed: it must be an "
                f"integer in [0, {_MAX_DOMAIN_ID}]"
            )
        env["ROS_DOMAIN_ID"] = str(domain_id)
    return env


def rclpy_available() -> bool:
    """True when ``rclpy`` can be found (the ``ros`` extra is installed); does not import it."""
    return importlib.util.find_spec("rclpy") is not None
