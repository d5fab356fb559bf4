"""Republish a recorded bag: the raw CDR messages with their recorded timing.

Messages go out in log-time order, each at start + (log_time - first_log_time) / rate, from one
publisher per topic (the recorded type; reliable, transient-local, which matches volatile and
transient-local subscribers alike, deep queue so a subscriber that keeps up receives every
message). ``clock=True`` also publishes ``rosgraph_msgs/Clock`` with the
recorded log time before each message whose time advanced (the recorded /clock topic is then
skipped, so there is one source of time).
"""

from __future__ import annotations

import time

from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from eha_analysis import bag as bagmod
from eha_common import qos
from eha_common import topics as node_io

REPLAY_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=20000,
                        reliability=ReliabilityPolicy.RELIABLE,
                        durability=DurabilityPolicy.TRANSIENT_LOCAL)


def load_messages(path, topics=None):
    """[(topic, msgtype, log_time_ns, raw)] of a bag, in log-time order; BagError if unusable."""
    bag = bagmod.open_bag(path)
    messages = list(bagmod.iter_raw(bag, topics))
    if not messages:
        what = f' on {", ".join(topics)}' if topics else ''
        raise bagmod.BagError(f'{bag.path}: no messages{what} to replay')
    return messages


def replay(node, messages, *, rate=1.0, clock=False, loop=False, wait_subscribers=0.0,
           should_stop=lambda: False, on_progress=None):
    """Publish ``messages`` from ``node``; returns the number of messages published."""
    if rate <= 0:
        raise ValueError('rate must be > 0')
    from rosgraph_msgs.msg import Clock
    if clock:
        messages = [m for m in messages if m[0] != node_io.CLOCK]
    pubs = {}
    for topic, msgtype, _t, _data in messages:
        if topic not in pubs:
            profile = qos.CLOCK_QOS if topic == node_io.CLOCK else REPLAY_QOS
            pubs[topic] = node.create_publisher(qos.message_type(msgtype), topic, profile)
    clock_pub = node.create_publisher(Clock, node_io.CLOCK, qos.CLOCK_QOS) if clock else None
    if wait_subscribers > 0:
        deadline = time.monotonic() + wait_subscribers
        while (any(p.get_subscription_count() < 1 for p in pubs.values())
               and time.monotonic() < deadline and not should_stop()):
            time.sleep(0.02)
    sent = 0
    t0 = messages[0][2]
    while True:
        start = time.monotonic()
        last_clock = None
        for topic, _msgtype, stamp, data in messages:
            if should_stop():
                return sent
            delay = start + (stamp - t0) * 1e-9 / rate - time.monotonic()
            if delay > 0.0005:
                time.sleep(delay)
            if clock_pub is not None and stamp != last_clock:
                msg = Clock()
                msg.clock.sec, msg.clock.nanosec = divmod(stamp, 1_000_000_000)
                clock_pub.publish(msg)
                last_clock = stamp
            pubs[topic].publish(data)
            sent += 1
            if on_progress is not None:
                on_progress(sent)
        if not loop:
            break
    from rclpy.duration import Duration
    for pub in pubs.values():  # reliable delivery of the tail before the node goes away
        pub.wait_for_all_acked(Duration(seconds=5.0))
    return sent
