"""ROS 2 node ``recorder``: records the EHA topics as raw CDR into a rosbag2/MCAP bag.

A thin shell around :class:`eha_analysis.bag_writer.BagWriter` (bag format, log-time choice and
crash tolerance are documented there). It drains its subscriptions in batches every
``drain_period`` seconds (one wake-up per batch, not one per message: at 1 kHz that is
about 8 messages per millisecond) and, after each batch, publishes on
``/eha/recorder/progress`` the last step it holds on every sampled topic; in lockstep the
plant never runs more than ``qos.RECORDER_WINDOW`` steps ahead of it, so no writer history
can overflow, however long the recorder stalls. In the composed layout the same node lives in
the system's process, the hot loop calls its drain on the same schedule, the samples of that
process reach it in-process (eha_common.intra) and its bag is written by a child process
(eha_analysis.bag_process: encoding, signing and writing on the second core); what it
acknowledges is what that child holds.

With ``record.spool_dir`` (the processes layout as ``eha run`` starts it) the nodes record
what they publish themselves (eha_common.spool) and this node merges their files into the
bag as they grow and, at the end, the rest (the bringup stops it after every node); it then
subscribes only to what no spool holds (``/diagnostics``) and nothing waits for it.

Parameters: ``bag_path`` (a new or empty directory, e.g. one the bringup claimed; relative
paths go under ``bags/``; a file or a non-empty directory is refused, exit 2, one line;
empty: ``rosbag2_<date>-<time>`` as rosbag2 names it),
``topics`` (default: every sampled topic, /clock, /diagnostics), ``storage`` (``mcap``),
``flush_period`` (s; what a SIGKILL can lose at most), ``drain_period`` (s), ``run_info``
(JSON object of strings: what ran, stored as the bag's ``custom_data``).
SIGINT/SIGTERM: drain until no message arrived for 0.3 s, finalise the bag, exit 0 (3 if a
foreign writer touched the recorded topics). A write
error (disk full) stops the recording with one line and exit 1; what was written stays
readable.
"""

import functools
import json
import sys
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

from eha_analysis.bag import PUBLISHED_KEY, BagError
from eha_analysis.bag_process import BagProcess
from eha_analysis.bag_writer import BagWriter
from eha_common.guard import ChainGuard
from eha_common.hot_loop import take
from eha_common.intra import Writer
from eha_common.node_params import NamedUndeclared, declare
from eha_common.node_process import run
from eha_common.params import COMMON_PARAMS, ParameterError, ParamSpec
from eha_common.spool import INDEX as SPOOL_INDEX
from eha_common.spool import SpoolMerge
from eha_common.status import RECORDING_STOPPED, report
from rclpy.node import Node
from sensor_msgs.msg import JointState

from eha_common import qos
from eha_common import topics as T

DEFAULT_TOPICS = [*T.SAMPLED_TOPICS, T.CLOCK, T.DIAGNOSTICS]

PARAMS = COMMON_PARAMS + (
    ParamSpec('bag_path', '', 'Bag directory to create (relative: under bags/; empty: '
              'rosbag2_<date>-<time>).', read_only=True),
    ParamSpec('topics', list(DEFAULT_TOPICS), 'Topics to record.', read_only=True),
    ParamSpec('storage', 'mcap', 'Storage plugin (only mcap).', choices=('mcap',),
              read_only=True),
    ParamSpec('flush_period', 0.25, 'Seconds between flushes of the chunk and metadata.yaml '
              '(what a SIGKILL can lose at most).', min=0.01, max=60.0, read_only=True),
    ParamSpec('drain_period', 0.01, 'Seconds between two batches taken from the readers.',
              min=1e-4, max=1.0, read_only=True),
    ParamSpec('run_info', '{}', 'JSON object: what ran (controller, trajectory, case, mode, '
              'layout, gains, plant, version), kept as the bag\'s custom_data.',
              read_only=True),
)


def resolve_bag_path(bag_path: str | Path, bags_dir: str | Path = 'bags') -> Path:
    path = Path(bag_path)
    return path if path.is_absolute() else Path(bags_dir) / path


class Recorder(NamedUndeclared, ChainGuard, Node):
    def __init__(self, intra: Any = None, **node_kwargs: Any) -> None:
        super().__init__('recorder', **node_kwargs)
        self.intra = intra
        p = declare(self, PARAMS)
        self.params = p
        topics = list(p['topics'])
        unknown = [t for t in topics if t not in T.TOPIC_TYPES]
        if unknown:
            raise BagError(f'unknown topic(s) {", ".join(unknown)} (known: '
                           f'{", ".join(T.TOPIC_TYPES)})')
        try:
            info = json.loads(p['run_info'])
            if not isinstance(info, dict):
                raise ValueError('not an object')
        except ValueError as exc:
            raise BagError(f'run_info must be a JSON object: {exc}') from None
        self.path = resolve_bag_path(p['bag_path'] or time.strftime('rosbag2_%Y_%m_%d-%H_%M_%S'))
        profiles = {t: qos.offered_qos(t, p['mode']) for t in topics}     # the publishers'
        # processes layout with spools (record.spool_dir): the nodes record what they
        # publish themselves and this node merges their files (eha_common.spool); it
        # subscribes only to the topics no spool holds (/diagnostics)
        self.merge = (SpoolMerge(p['record.spool_dir'])
                      if p['record.spool_dir'] and intra is None else None)
        # composed layout: the bag is written by a child process (the second core), which
        # encodes the in-process samples itself; alone: in this process
        make = BagProcess if intra is not None else BagWriter
        self.writer: BagProcess | BagWriter = make(
            self.path, {t: T.TOPIC_TYPES[t] for t in topics}, qos=profiles,
            flush_period=p['flush_period'], custom_data={k: str(v) for k, v in info.items()})
        self.ts_ns = int(round(p['control_period'] * 1e9))
        # foreign writers are reported; with a run key, unsigned samples are not recorded
        self.guard_init([t for t in topics if t in T.SAMPLED_TOPICS], period=0.5)
        use_sim = self.get_parameter('use_sim_time').value
        clock = self.get_clock()
        self._now_ns = (lambda: clock.now().nanoseconds) if use_sim else time.time_ns
        self._subs = []
        for topic in topics:
            conn = self.writer.connections[topic]
            if self.merge is not None and topic in SPOOL_INDEX:
                continue
            if intra is not None and topic in intra and isinstance(self.writer, BagProcess):
                # in-process samples go to the bag writer as published (no tag check: only
                # this process's writers deliver them)
                intra.add_sink(topic, functools.partial(self.writer.add_sample, topic),
                               self.get_name())
                continue

            # the batches take the messages (drain); a message an executor takes (parameter
            # and graph housekeeping) is written here, so none is ever lost
            def write_one(data: bytes, _conn: Any = conn, _topic: str = topic) -> None:
                if self.error is None and self._authentic(_topic, data):
                    try:
                        self.writer.write(_conn, self._now_ns(), data)
                    except BagError as exc:
                        self._failed(exc)
            sub = self.create_subscription(qos.message_type(T.TOPIC_TYPES[topic]), topic,
                                           write_one, qos.RECORDER_QOS, raw=True)
            self._subs.append((sub, self.writer.connections[topic]))
        self._sampled = [self.writer.connections[t] for t in topics if t in T.SAMPLED_TOPICS]
        self._progress = Writer(self.create_publisher(JointState, T.RECORDER_PROGRESS,
                                                      qos.control_qos(p['mode'])),
                                T.RECORDER_PROGRESS, self.key, intra, self.get_name())
        self._acked = 0
        #: in the composed layout's process (set by eha_system): small batches every period
        self.shares_process = False
        self.received = 0
        self.error: str | None = None
        self.exit_code = 0
        self.done = False
        self._next_drain = time.monotonic()
        self.get_logger().info(f'recording {len(topics)} topics to {self.path}')

    # -- draining --------------------------------------------------------------------------
    def drain(self, budget: float | None = None) -> int:
        """Take the messages waiting in the readers (for at most ``budget`` seconds), write
        them, acknowledge; -> count."""
        if self.error is not None:
            return 0
        now = self._now_ns()
        end = time.monotonic() + budget if budget is not None else None
        n = 0
        try:
            items = []
            for sub, conn in self._subs:
                while end is None or time.monotonic() < end:
                    taken = take(sub, guarded=True)
                    if taken is None:
                        break
                    if self._authentic(conn.topic, taken):
                        items.append((conn, taken))
            # BagProcess: with the in-process samples handed over since the last batch
            n = self.writer.write_batch(items, now)
            if self.merge is not None:
                n += self._write_spooled(self.merge.poll())
            self.writer.maybe_flush()
            self.received += n
            self._acknowledge()
        except BagError as exc:
            self._failed(exc)
        return n

    def _acknowledge(self) -> None:
        """Publish the last step held on every sampled topic, if it advanced."""
        counts = self.writer.counts()
        held = min(counts.get(c.topic, 0) for c in self._sampled) if self._sampled else 0
        if held > self._acked:
            self._acked = held
            k = held - 1
            self._progress.publish(k * self.ts_ns / 1e9, (float(held),))

    def _write_spooled(self, records: Sequence[tuple[str, int, bytes]]) -> int:
        """Write merged spool records (topic, log ns, CDR), one call per log time."""
        conns = self.writer.connections
        write = self.writer.write_batch
        n, i, end = 0, 0, len(records)
        while i < end:
            ns = records[i][1]
            j = i
            group = []
            while j < end and records[j][1] == ns:
                topic, _, data = records[j]
                conn = conns.get(topic)
                if conn is not None and self._authentic(topic, data):
                    group.append((conn, data))
                j += 1
            n += write(group, ns)
            i = j
        return n

    def _authentic(self, topic: str, data: bytes) -> bool:
        """True if the sample may be recorded: without a run key, or signed with it (the
        tag is checked here, on receipt; the bag keeps the sample with its tag blanked:
        eha_analysis.bag_writer). A foreign sample is refused and counted."""
        if self.key is None or T.verify(topic, data, self.key):
            return True
        self.refuse_foreign(topic, f'unsigned sample on {topic} not recorded')
        return False

    def exit_status(self) -> int:
        return self.guard_exit(self.exit_code)

    def _failed(self, exc: BagError) -> None:
        self.error = str(exc)
        self.exit_code = 1
        self.done = True
        self.get_logger().error(f'recording stopped: {exc}')
        report(self.get_name(), RECORDING_STOPPED, error=str(exc))

    def hot_timers(self) -> tuple[tuple[Callable[[], float], Callable[[], None], float], ...]:
        """The hot loop's schedule in the composed layout: lockstep, a batch every
        drain_period; realtime, a small batch every control period, bounded to a quarter of
        it, so the control chain never waits long for the recorder."""
        period = (self.params['control_period']
                  if self.params['mode'] == 'realtime' and self.shares_process
                  else self.params['drain_period'])
        return ((lambda: self._next_drain, self._tick, period),)

    def _tick(self) -> None:
        if self.params['mode'] == 'realtime' and self.shares_process:
            ts = self.params['control_period']
            self._next_drain = time.monotonic() + ts
            self.drain(budget=0.25 * ts)
        else:
            self._next_drain = time.monotonic() + self.params['drain_period']
            self.drain()

    def settle(self, quiet: float = 0.3, timeout: float = 30.0) -> None:
        """Drain until no message arrived for ``quiet`` seconds."""
        end = time.monotonic() + timeout
        quiet_since = time.monotonic()
        while time.monotonic() - quiet_since < quiet and time.monotonic() < end:
            if self.drain():
                quiet_since = time.monotonic()
            time.sleep(0.02)

    def finish(self) -> None:
        """Drain until quiet (with spools: merge what the nodes' files still hold; the
        bringup stops the recorder last, once every node has closed its file), then
        finalise the bag."""
        self.settle()
        if self.merge is not None and self.error is None:
            try:
                self.received += self._write_spooled(self.merge.rest())
            except BagError as exc:
                self._failed(exc)
            self.merge.close()
            # what the nodes published (their files' END records), so that a reader of the
            # bag tells a lost sample from a period a real-time node skipped
            published = self.merge.published()
            if published is not None and isinstance(self.writer, BagWriter):
                self.writer.custom_data[PUBLISHED_KEY] = json.dumps(published, sort_keys=True)
            else:
                self.get_logger().warn('a spool file has no end record (its writer died or '
                                       'failed): the published counts are not in the bag')
            if self.error is None:
                for path in self.merge.files():
                    path.unlink(missing_ok=True)
        try:
            self.writer.close()
        except BagError as exc:
            if self.error is None:
                self._failed(exc)
        counts = self.writer.counts()
        self.get_logger().info(
            f'closed {self.path}: {sum(counts.values())} messages '
            + ', '.join(f'{t}={n}' for t, n in counts.items()))


def main(argv: Sequence[str] | None = None) -> int:
    return run(Recorder, argv, name='recorder', startup_errors=(ParameterError, BagError))


if __name__ == '__main__':
    sys.exit(main())
