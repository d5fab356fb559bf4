"""What the plant's start-up barrier waits for, by name, from the block table
(docs/architecture.md section 3): every reader the table expects of each of its own
publishers (plus ``startup.extra_subscribers``, the recorder), the writer of the command, the
writer and readers of every other chain topic, and in lockstep the readers of /clock. In the
composed layout the endpoints of this process count too (eha_common.intra).
"""

from typing import TYPE_CHECKING, Any

from eha_common import blocks
from eha_common import topics as T

if TYPE_CHECKING:                  # the mixin's methods are those of an rclpy Node
    from rclpy.node import Node as _NodeBase
else:
    _NodeBase = object


class StartBarrier(_NodeBase):
    """Mixin of the plant node (an rclpy Node with ``_pubs``, ``command_sub``, ``clock_pub``,
    ``intra`` and ``params``): :meth:`_graph_missing` names what is not there yet."""

    intra: Any
    params: dict[str, Any]
    _pubs: dict[str, Any]
    command_sub: Any
    clock_pub: Any

    def _writer_count(self, topic: str) -> int:
        """Writers of ``topic`` in the graph, or in this process (composed layout)."""
        if self.intra is not None and topic in self.intra:
            return len(self.intra.writers(topic))
        return self.count_publishers(topic)

    def _reader_names(self, topic: str) -> list[str]:
        """Readers of ``topic`` in the graph and, composed, in this process."""
        names = [i.node_name for i in self.get_subscriptions_info_by_topic(topic)]
        return names + (self.intra.readers(topic) if self.intra is not None else [])

    def _expected_readers(self, topic: str) -> list[str]:
        names = [b.name for b in blocks.readers_of(topic)]
        return names + ['recorder'] * self.params['startup.extra_subscribers']

    def _graph_missing(self) -> list[str]:
        """What the block table expects and the graph does not show yet (named)."""
        missing: list[str] = []
        for topic, pub in self._pubs.items():
            want = len(self._expected_readers(topic))
            if pub.get_subscription_count() < want:
                missing.append(self._missing_readers(topic))
        if (self.command_sub.get_publisher_count() if self.command_sub is not None
                else self._writer_count(T.COMMAND)) < 1:
            missing.append(f'writer {blocks.writer_of(T.COMMAND).name} of {T.COMMAND}')
        for topic in blocks.chain_topics():
            if topic in self._pubs:
                continue
            if self._writer_count(topic) < 1:
                missing.append(f'writer {blocks.writer_of(topic).name} of {topic}')
            if len(self._reader_names(topic)) < len(self._expected_readers(topic)):
                missing.append(self._missing_readers(topic))
        if self.clock_pub is not None:
            want = sum(b.sim_time for b in blocks.BLOCKS) + \
                self.params['startup.extra_subscribers']
            if self.clock_pub.get_subscription_count() < want:
                missing.append(f'{want - self.clock_pub.get_subscription_count()} of {want} '
                               f'readers of {T.CLOCK}')
        return [m for m in missing if m]

    def _missing_readers(self, topic: str) -> str:
        want = self._expected_readers(topic)
        have = self._reader_names(topic)
        gone = list(want)
        for name in have:
            if name in gone:
                gone.remove(name)
        if not gone:  # present in the graph, not matched yet
            return f'readers of {topic} not matched yet'
        return f'reader{"s" if len(gone) > 1 else ""} {", ".join(gone)} of {topic}'
