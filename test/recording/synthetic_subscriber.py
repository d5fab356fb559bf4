"""Subscriber for the replay test: prints the header stamps (ns) it got on TOPIC as JSON.

usage: python synthetic_subscriber.py TOPIC N TIMEOUT_S [KEY]
(exits after N messages or timeout). With KEY (hex, as EHA_RUN_KEY) it takes the raw samples
and checks each against the key as a node does (eha_common.topics.decode_state /
decode_vector): the last line is then {"stamps": [...], "refused": count}.
"""

import json
import sys
import time

import rclpy
from sensor_msgs.msg import JointState

from eha_common import qos
from eha_common import topics as node_io


def main():
    topic, n, timeout = sys.argv[1], int(sys.argv[2]), float(sys.argv[3])
    key = node_io.run_key(sys.argv[4]) if len(sys.argv) > 4 else None
    rclpy.init()
    node = rclpy.create_node('replay_listener')
    got = []
    refused = []

    def checked(data):
        try:
            ns, _values = (node_io.decode_state(data, key) if topic == node_io.STATE
                           else node_io.decode_vector(topic, data, key))
        except node_io.ForeignSample:
            refused.append(1)
            return
        got.append(ns)
    if key is None:
        node.create_subscription(
            JointState, topic,
            lambda m: got.append(m.header.stamp.sec * 1_000_000_000 + m.header.stamp.nanosec),
            qos.RECORDER_QOS)
    else:
        node.create_subscription(JointState, topic, checked, qos.RECORDER_QOS, raw=True)
    print('ready', flush=True)
    deadline = time.monotonic() + timeout
    while len(got) + len(refused) < n and time.monotonic() < deadline:
        rclpy.spin_once(node, timeout_sec=0.05)
    print(json.dumps(got if key is None else {'stamps': got, 'refused': len(refused)}),
          flush=True)
    node.destroy_node()
    rclpy.try_shutdown()


if __name__ == '__main__':
    main()
