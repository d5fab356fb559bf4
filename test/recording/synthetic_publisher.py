"""Synthetic publisher for the recorder tests: N stamped samples per topic at a fixed rate.

usage: python synthetic_publisher.py N RATE_HZ TOPIC [TOPIC ...]
Waits until every topic has a subscriber, publishes sample k (t_k = k / RATE) on every topic,
prints 'done <N>' and then stays alive (so reliable delivery can complete) until stdin closes
or it gets SIGTERM/SIGINT.
"""

import sys
import time

import rclpy
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.serialization import serialize_message
from sensor_msgs.msg import JointState

from eha_common import qos
from eha_common import topics as node_io

QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=20000,
                 reliability=ReliabilityPolicy.RELIABLE,
                 durability=DurabilityPolicy.TRANSIENT_LOCAL)


def sample(topic, k, rate):
    t = k / rate
    if topic == node_io.STATE:
        return qos.state_msg(t, 0.001 * k, 0.01, 1.0 * k)
    names = node_io.LAYOUTS[topic]
    return qos.vector_msg(topic, t, [float(k + i) for i in range(len(names))])


def main():
    n, rate, topics = int(sys.argv[1]), float(sys.argv[2]), sys.argv[3:]
    rclpy.init()
    node = rclpy.create_node('synthetic_publisher')
    pubs = [node.create_publisher(JointState, t, QOS) for t in topics]
    deadline = time.monotonic() + 30
    while any(p.get_subscription_count() < 1 for p in pubs):
        if time.monotonic() > deadline:
            print('no subscriber', flush=True)
            return 1
        time.sleep(0.05)
    time.sleep(0.3)  # let discovery settle on both sides
    payloads = [[serialize_message(sample(t, k, rate)) for k in range(n)] for t in topics]
    start = time.monotonic()
    for k in range(n):
        target = start + k / rate
        delay = target - time.monotonic()
        if delay > 0:
            time.sleep(delay)
        for pub, data in zip(pubs, payloads, strict=False):
            pub.publish(data[k])
    elapsed = time.monotonic() - start
    print(f'done {n} {elapsed:.3f}', flush=True)
    try:
        sys.stdin.read()
    except KeyboardInterrupt:
        pass
    node.destroy_node()
    rclpy.try_shutdown()
    return 0


if __name__ == '__main__':
    sys.exit(main())
