"""Defending the control chain at the application level (DDS Security is not available in
these wheels): the :class:`ChainGuard` mixin of every node that reads chain topics.

- **Foreign writers.** The block table names the one writer of every chain topic
  (``blocks.writer_of``). Every few tenths of a second the node counts the publishers of the
  topics it reads; any other writer is reported at once (ERROR on the console, an ERROR
  status on ``/diagnostics``), naming its node.
- **Foreign samples.** With a run key (``EHA_RUN_KEY``, see ``eha_common.topics``) every
  sample is signed; a sample that is not signed with the key is refused, counted and
  reported, whoever sent it.
- **Malformed and non-finite samples** (a message that does not decode, a value that is not
  finite) are dropped, counted (``dropped``) and warned about through the node's
  rate-limited ``log`` (:meth:`ChainGuard.receive`, :meth:`ChainGuard.receive_values`: the
  one place every node handles what arrives on a chain topic).
- A lockstep node whose inputs were touched (a foreign writer seen, or a foreign sample
  refused) ends with exit code 3 and says so; a realtime node reports it within a second
  and ends with 3 too.
"""

import os
from collections.abc import Callable, Iterable
from typing import TYPE_CHECKING, Any

from diagnostic_msgs.msg import DiagnosticStatus, KeyValue

from eha_common import blocks
from eha_common import topics as T
from eha_common.intra import finite

TOUCHED_EXIT = 3
#: the node name rmw gives a writer whose participant has not announced its nodes (yet)
UNKNOWN_NODE = '_NODE_NAME_UNKNOWN_'
#: checks (of ``period``) a writer may stay unnamed before it is reported as UNNAMED
UNNAMED_CHECKS = 10
UNNAMED = 'a writer with no ROS node name'

if TYPE_CHECKING:      # what the mixin is mixed into: an rclpy Node (untyped: Any)
    from rclpy.node import Node as _NodeBase
else:
    _NodeBase = object


class ChainGuard(_NodeBase):
    """Mixin for rclpy Nodes; call :meth:`guard_init` after ``Node.__init__``."""

    #: the node's rate-limited log, ``log(key, text)`` (set by the node: RateLimitedLog)
    log: Any

    def guard_init(self, topics: Iterable[str], period: float = 0.2) -> None:
        self.key = T.run_key(os.environ.get(T.KEY_ENV, ''))
        topics = list(topics)
        self._watch = {t: blocks.writer_of(t).name for t in topics}
        self._counts = {t: 1 for t in topics}
        #: topic -> checks in a row that saw a writer whose node name is not known yet
        self._unnamed = {t: 0 for t in topics}
        #: topic -> sorted node names of unexpected writers
        self.foreign_writers: dict[str, list[str]] = {}
        self.foreign_samples = 0
        self.dropped = 0                # malformed or non-finite samples
        self._ever_foreign = False
        self.create_timer(period, self._check_writers)

    @property
    def touched(self) -> bool:
        return self._ever_foreign or self.foreign_samples > 0

    def _check_writers(self) -> None:
        for topic, writer in self._watch.items():
            n = self.count_publishers(topic)
            if n == self._counts[topic] and n <= 1 and topic not in self.foreign_writers:
                continue
            names = [i.node_name for i in self.get_publishers_info_by_topic(topic)]
            if UNKNOWN_NODE in names:
                # discovered before its node's name: look again at the next checks; beside
                # another writer (n > 1: the block table names one), a writer still unnamed
                # after UNNAMED_CHECKS (a loaded machine, or a plain DDS writer that never
                # announces a ROS node) is foreign all the same; the only writer is waited for
                self._unnamed[topic] = self._unnamed[topic] + 1 if n > 1 else 0
                if self._unnamed[topic] < UNNAMED_CHECKS:
                    continue
                names = [UNNAMED if w == UNKNOWN_NODE else w for w in names]
            self._unnamed[topic] = 0
            self._counts[topic] = n
            if writer in names:
                names.remove(writer)
            extra = sorted(names)
            if extra and extra != self.foreign_writers.get(topic):
                self.foreign_writers[topic] = extra
                self._ever_foreign = True
                self.get_logger().error(
                    f'foreign writer on {topic}: {", ".join(extra)} (the block table names '
                    f'only {writer}); its samples are refused where they can be told apart '
                    f'(run key), and this run will end with exit code {TOUCHED_EXIT}')
            elif not extra and topic in self.foreign_writers:
                self.get_logger().warn(f'foreign writer on {topic} gone')
                del self.foreign_writers[topic]

    def refuse_foreign(self, topic: str, exc: object) -> None:
        self.foreign_samples += 1
        self.get_logger().error(f'{exc} ({self.foreign_samples} foreign samples so far)',
                                throttle_duration_sec=1.0)

    def receive(self, topic: str, data: bytes,
                handle: Callable[[int, tuple[float, ...]], object]) -> None:
        """A raw CDR sample of ``topic`` over DDS: decoded (checked against the run key) and
        handed to ``handle(ns, values)``; a foreign sample is refused, a malformed one
        dropped."""
        try:
            ns, values = (T.decode_state(data, self.key) if topic == T.STATE
                          else T.decode_vector(topic, data, self.key))
        except T.ForeignSample as exc:
            self.refuse_foreign(topic, exc)
            return
        except T.BadMessage as exc:
            self.drop(topic, exc)
            return
        handle(ns, values)

    def receive_values(self, topic: str, ns: int, values: tuple[float, ...],
                       handle: Callable[[int, tuple[float, ...]], object]) -> None:
        """A sample delivered in-process (eha_common.intra: the values as published): handed
        to ``handle(ns, values)`` unless a value is not finite (dropped)."""
        if not finite(values):
            self.drop(topic, 'non-finite value')
            return
        handle(ns, values)

    def drop(self, topic: str, reason: object) -> None:
        self.dropped += 1
        self.log(('drop', topic), f'dropped message on {topic}: {reason} ({self.dropped} so '
                 f'far)')

    def guard_status(self) -> Any:
        """A DiagnosticStatus when the chain was touched, else None."""
        if not self.touched:
            return None
        st = DiagnosticStatus(level=DiagnosticStatus.ERROR, hardware_id='eha',
                              name=f'{self.get_name()}: foreign writers',
                              message='control chain touched by a foreign writer')
        st.values = [KeyValue(key='foreign_samples', value=str(self.foreign_samples))] + [
            KeyValue(key=f'writers {t}', value=', '.join(n))
            for t, n in self.foreign_writers.items()]
        return st

    def guard_exit(self, code: int) -> int:
        """The node's exit code given the guard's findings (reported once)."""
        if code == 0 and self.touched:
            self.get_logger().error(
                f'the control chain was touched by a foreign writer '
                f'({self.foreign_samples} foreign samples refused; writers: '
                f'{self.foreign_writers or "gone"}): exit code {TOUCHED_EXIT}')
            return TOUCHED_EXIT
        return code
