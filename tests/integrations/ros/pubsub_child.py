"""Child process for tests/integrations/ros/test_env.py: a ROS 2 publisher or subscriber of
std_msgs/String.

Usage: ``python pubsub_child.py pub|sub TOPIC PAYLOAD TIMEOUT_S``.  The subscriber prints the
first payload it receives and exits 0 (exit 3 on timeout); the publisher publishes PAYLOAD at
20 Hz until TIMEOUT_S has passed or it is terminated.  The environment (discovery range, DDS
profile, domain) comes from the parent.
"""

import sys
import time

import rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.qos import QoSProfile, ReliabilityPolicy
from std_msgs.msg import String


def main() -> int:
    role, topic, payload, timeout_s = sys.argv[1], sys.argv[2], sys.argv[3], float(sys.argv[4])
    rclpy.init()
    node = rclpy.create_node(f"trackmpc_env_test_{role}")
    qos = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
    received: list[str] = []
    if role == "pub":
        publisher = node.create_publisher(String, topic, qos)
    else:
        node.create_subscription(String, topic, lambda msg: received.append(msg.data), qos)
    deadline = time.monotonic() + timeout_s
    status = 3
    try:
        while time.monotonic() < deadline:  # a SIGTERM from the test ends the loop, see below
            if role == "pub":
                publisher.publish(String(data=payload))
            rclpy.spin_once(node, timeout_sec=0.05)
            if received:
                sys.stdout.write(received[0] + "\n")
                status = 0
                break
        else:
            status = 0 if role == "pub" else 3
    except (ExternalShutdownException, KeyboardInterrupt):
        status = 0 if role == "pub" else 3  # terminated by the test
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    return status


if __name__ == "__main__":
    sys.exit(main())
