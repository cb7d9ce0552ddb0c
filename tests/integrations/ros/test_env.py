"""The loopback-only ROS 2 environment: a publisher and a subscriber in two processes exchange a
message, and every receive socket of both binds to 127.0.0.1.

Sockets are read from /proc (the children's socket inodes joined with /proc/net/udp), so the
check needs no `ss`.  Fast DDS binds its receive sockets to fixed ports (the RTPS port formula
7400 + 250 * domain + ..., and 7000); send-only sockets are bound to port 0, i.e. get a port from
the kernel's ephemeral range.  The assertion: every fixed-port socket is on 127.0.0.1.
"""

from __future__ import annotations

import os
import socket
import struct
import subprocess
import sys
import time
from pathlib import Path

import pytest

from trackmpc.integrations.ros.env import fastdds_profile_path, rclpy_available, ros_environment

pytestmark = pytest.mark.skipif(
    not rclpy_available(), reason="rclpy is not importable: the 'ros' extra is not installed"
)

CHILD = Path(__file__).with_name("pubsub_child.py")


def _ephemeral_range() -> tuple[int, int]:
    low, high = Path("/proc/sys/net/ipv4/ip_local_port_range").read_text().split()
    return int(low), int(high)


def _udp_sockets(pid: int) -> list[tuple[str, int]]:
    """(local IPv4 address, port) of every UDP socket the process holds."""
    inodes = set()
    for fd in Path(f"/proc/{pid}/fd").iterdir():
        try:
            target = os.readlink(fd)
        except OSError:
            continue
        if target.startswith("socket:["):
            inodes.add(target[8:-1])
    found = []
    for line in Path("/proc/net/udp").read_text().splitlines()[1:]:
        fields = line.split()
        if fields[9] in inodes:
            hex_addr, hex_port = fields[1].split(":")
            addr = socket.inet_ntoa(struct.pack("<I", int(hex_addr, 16)))
            found.append((addr, int(hex_port, 16)))
    return found


def test_environment_variables():
    env = ros_environment(domain_id=7, base={"ROS_LOCALHOST_ONLY": "1", "PATH": "/bin"})
    assert env["ROS_AUTOMATIC_DISCOVERY_RANGE"] == "LOCALHOST"
    assert env["RMW_IMPLEMENTATION"] == "rmw_fastrtps_cpp"
    assert env["ROS_DOMAIN_ID"] == "7" and env["PATH"] == "/bin"
    assert "ROS_LOCALHOST_ONLY" not in env
    profile = Path(env["FASTRTPS_DEFAULT_PROFILES_FILE"])
    assert profile == fastdds_profile_path() and profile.is_file()
    text = profile.read_text()
    assert "<address>127.0.0.1</address>" in text
    assert "<useBuiltinTransports>false</useBuiltinTransports>" in text
    with pytest.raises(ValueError, match="domain_id"):
        ros_environment(domain_id=232)


@pytest.mark.skipif(not Path("/proc/net/udp").exists(), reason="needs Linux /proc")
def test_pub_sub_over_loopback_only():
    domain = 1 + os.getpid() % 100  # concurrent test runs on one machine must not cross-talk
    env = ros_environment(domain_id=domain)
    topic, payload = "/trackmpc_env_test", f"hello-{os.getpid()}"
    sub = subprocess.Popen(
        [sys.executable, str(CHILD), "sub", topic, payload, "60"],
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    pub = subprocess.Popen(
        [sys.executable, str(CHILD), "pub", topic, payload, "60"],
        env=env,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        text=True,
    )
    sockets: dict[int, list[tuple[str, int]]] = {}
    try:
        # Both participants are up once each holds its fixed-port receive sockets.
        low, _ = _ephemeral_range()
        for _ in range(200):
            for proc in (sub, pub):
                if proc.poll() is None:
                    sockets[proc.pid] = _udp_sockets(proc.pid)
            if all(any(port < low for _, port in sockets.get(p.pid, [])) for p in (sub, pub)):
                break
            time.sleep(0.1)
        out, err = sub.communicate(timeout=60)
    finally:
        for proc in (pub, sub):
            if proc.poll() is None:
                proc.terminate()
                proc.wait(timeout=30)
    assert sub.returncode == 0, f"no message arrived over loopback DDS: {err[-2000:]}"
    assert out.strip() == payload
    low, high = _ephemeral_range()
    for pid, socks in sockets.items():
        fixed = [(a, p) for a, p in socks if not low <= p <= high]
        assert fixed, f"process {pid} bound no receive socket: {socks}"
        assert all(a == "127.0.0.1" for a, _ in fixed), (
            f"a receive socket of process {pid} is not on the loopback interface: {fixed}"
        )
        rtps_base = 7400 + 250 * domain
        assert any(rtps_base <= p < rtps_base + 250 for _, p in fixed), fixed
