"""ROS 2 node ``recorder``: records the EHA topics as raw CDR into a rosbag2/MCAP bag.

A thin shell around :class:`eha_analysis.bag.BagWriter` (bag format, log-time choice and crash
tolerance are documented there). Parameters:

- ``bag_path`` (string): bag directory to create; relative paths go under ``bags/``. An existing
  path is refused (exit 2, one line).
- ``topics`` (string array): topics to record; default every sampled topic + /clock +
  /diagnostics. Only topics with a known type (``bag.TOPIC_TYPES``) can be recorded.
- ``storage`` (string): ``mcap`` (the only storage).
- ``flush_period`` (double, s): how often the pending chunk and metadata.yaml hit the disk
  (what a SIGKILL can lose at most); default 0.25.

Subscriptions take raw bytes (``raw=True``) with ``qos.RECORDER_QOS`` for the sampled
topics and ``AUX_QOS`` (reliable, volatile, same depth) for /clock and /diagnostics; the
callback only stamps the receive time and appends (rclpy's EventsExecutor: about 2.5x less CPU
than the SingleThreadedExecutor at 7 kHz; ``EHA_RECORDER_EXECUTOR=single`` switches back).
SIGINT/SIGTERM: spin until no message arrived for 0.3 s, then finalize the bag and exit 0.
"""

import os
import signal
import sys
import time
from pathlib import Path

import rclpy
from eha_analysis.bag import TOPIC_TYPES, BagError, BagWriter
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from eha_common import qos
from eha_common import topics as node_io

DEFAULT_TOPICS = [*node_io.SAMPLED_TOPICS, node_io.CLOCK, node_io.DIAGNOSTICS]
# /clock and /diagnostics: reliable with the recorder's deep queue, but volatile, which matches
# every reliable publisher (volatile or transient-local, e.g. CLOCK_QOS or a default-QoS
# diagnostics publisher); a transient-local subscription would refuse volatile publishers.
AUX_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=qos.RECORDER_QOS.depth,
                     reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.VOLATILE)


def resolve_bag_path(bag_path, bags_dir='bags'):
    path = Path(bag_path)
    return path if path.is_absolute() else Path(bags_dir) / path


def _import_type(msgtype):
    pkg, _, name = msgtype.split('/')
    module = __import__(f'{pkg}.msg', fromlist=[name])
    return getattr(module, name)


class Recorder(Node):
    def __init__(self):
        super().__init__('recorder')
        self.declare_parameter('bag_path', '')
        self.declare_parameter('topics', DEFAULT_TOPICS)
        self.declare_parameter('storage', 'mcap')
        self.declare_parameter('flush_period', 0.25)
        bag_path = self.get_parameter('bag_path').value
        topics = list(self.get_parameter('topics').value)
        storage = self.get_parameter('storage').value
        if storage != 'mcap':
            raise BagError(f'storage {storage!r} not supported (only mcap)')
        if not bag_path:
            bag_path = time.strftime('rosbag2_%Y_%m_%d-%H_%M_%S')
        unknown = [t for t in topics if t not in TOPIC_TYPES]
        if unknown:
            raise BagError(f'unknown topic(s) {", ".join(unknown)} (known: '
                           f'{", ".join(TOPIC_TYPES)})')
        self.path = resolve_bag_path(bag_path)
        profiles = {t: qos.RECORDER_QOS if t in node_io.SAMPLED_TOPICS else AUX_QOS
               for t in topics}
        self.writer = BagWriter(self.path, {t: TOPIC_TYPES[t] for t in topics}, qos=profiles,
                                flush_period=self.get_parameter('flush_period').value)
        self.last_rx = time.monotonic()
        use_sim = self.get_parameter('use_sim_time').value
        clock = self.get_clock()
        write = self.writer.write
        now_ns = (lambda: clock.now().nanoseconds) if use_sim else time.time_ns
        self.subs = []
        for topic in topics:
            conn = self.writer.connections[topic]

            def callback(data, _conn=conn):
                write(_conn, now_ns(), data)
            self.subs.append(self.create_subscription(
                _import_type(TOPIC_TYPES[topic]), topic, callback, profiles[topic], raw=True))
        self.timer = self.create_timer(0.05, self.writer.maybe_flush)
        self.get_logger().info(f'recording {len(topics)} topics to {self.path}')

    def finish(self):
        self.writer.close()
        counts = self.writer.counts()
        self.get_logger().info(
            f'closed {self.path}: {sum(counts.values())} messages '
            + ', '.join(f'{t}={n}' for t, n in counts.items()))


def main(argv=None):
    stop = {'flag': False}

    def on_signal(signum, _frame):
        stop['flag'] = True
    rclpy.init(args=argv, signal_handler_options=rclpy.signals.SignalHandlerOptions.NO)
    signal.signal(signal.SIGINT, on_signal)
    signal.signal(signal.SIGTERM, on_signal)
    try:
        node = Recorder()
    except BagError as exc:
        print(f'recorder: error: {exc}', file=sys.stderr)
        rclpy.try_shutdown()
        return 2
    if os.environ.get('EHA_RECORDER_EXECUTOR', 'events') == 'events':
        from rclpy.experimental import EventsExecutor
        executor = EventsExecutor()
    else:
        executor = rclpy.executors.SingleThreadedExecutor()
    executor.add_node(node)
    try:
        while not stop['flag']:
            executor.spin_once(timeout_sec=0.1)
        # Drain: keep taking until the queues stayed quiet for 0.3 s.
        quiet_since = time.monotonic()
        before = node.writer.count
        while time.monotonic() - quiet_since < 0.3:
            executor.spin_once(timeout_sec=0.05)
            if node.writer.count != before:
                before = node.writer.count
                quiet_since = time.monotonic()
        node.finish()
    finally:
        executor.shutdown()
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


if __name__ == '__main__':
    sys.exit(main())
