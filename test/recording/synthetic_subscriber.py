"""Subscriber for the replay test: prints the header stamps (ns) it got on TOPIC as JSON.

usage: python synthetic_subscriber.py TOPIC N TIMEOUT_S   (exits after N messages or timeout)
"""

import json
import sys
import time

import rclpy
from sensor_msgs.msg import JointState

from eha_common import qos


def main():
    topic, n, timeout = sys.argv[1], int(sys.argv[2]), float(sys.argv[3])
    rclpy.init()
    node = rclpy.create_node('replay_listener')
    got = []
    node.create_subscription(
        JointState, topic,
        lambda m: got.append(m.header.stamp.sec * 1_000_000_000 + m.header.stamp.nanosec),
        qos.RECORDER_QOS)
    print('ready', flush=True)
    deadline = time.monotonic() + timeout
    while len(got) < n and time.monotonic() < deadline:
        rclpy.spin_once(node, timeout_sec=0.05)
    print(json.dumps(got), flush=True)
    node.destroy_node()
    rclpy.try_shutdown()


if __name__ == '__main__':
    main()
