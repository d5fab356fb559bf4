"""Intra-process delivery for the composed layout: the nodes of one process hand each other
their samples directly, the way rclcpp's intra-process communication
(``use_intra_process_comms``) does for nodes in one component container.

- Every sample is still published over DDS, on the same topic with the same QoS, whenever a
  reader in another process is matched, so ``ros2 topic echo``, a recorder or a replacement
  node in another process see it and take part (with none, the CDR encoding is skipped).
- A reader in the same process as a topic's writer takes that topic from the in-process
  queue and has no DDS subscription for it (rclcpp's intra-process subscriptions ignore
  local publications in the same way), so nothing is delivered twice. It receives the values
  the writer published, so it need not decode CDR or check a tag: no foreign sample can come
  this way, and a foreign writer on such a topic is still reported by the guard's graph
  check (eha_common.guard) and ends the run with its exit code.
- Topics written in another process (an excluded block, ``/clock``, ``/diagnostics``) are
  read over DDS as in the ``processes`` layout.

Delivery is first in, first out: a callback that publishes only queues, and the hot loop
(eha_common.hot_loop) drains the queue between its waits, so the chain never recurses.
Measured (``python bench/bench_delivery.py --only d,f``): a round trip (two deliveries)
between two nodes of one process costs 19-36 us of its thread through DDS (publish, wait,
take), 2.4 us through this queue.

No ROS imports: the shells pass their rclpy publishers in (:class:`Writer`).
"""

import math
import time
from collections import deque
from collections.abc import Callable, Iterable, Sequence
from typing import Any

from eha_common import topics as T

#: an in-process reader's callback or sink: (stamp [ns], values)
OnValues = Callable[[int, tuple[float, ...]], object]
#: a queued delivery: (callback, stamp [ns], values)
Delivery = tuple[OnValues, int, tuple[float, ...]]


class IntraProcess:
    """The in-process readers and the delivery queue of one process.

    ``topics``: the topics some node of this process writes (the outputs of the blocks it
    holds; eha_bringup.composed derives them from the block table).
    """

    def __init__(self, topics: Iterable[str]) -> None:
        self.topics = frozenset(topics)
        #: (priority, queue, callback(ns, values))
        self._readers: dict[str, list[tuple[int, deque[Delivery], OnValues]]] = {
            t: [] for t in self.topics}
        self._sinks: dict[str, list[OnValues]] = {t: [] for t in self.topics}  # called at once
        self._names: dict[str, list[str]] = {t: [] for t in self.topics}  # readers' nodes
        self._writers: dict[str, list[str]] = {t: [] for t in self.topics}
        #: one queue per priority, highest first: the critical path (the plant and the force
        #: loop, priority 60 in the block table) runs before the blocks off it
        self._queues: dict[int, deque[Delivery]] = {}
        self._order: list[deque[Delivery]] = []
        self.delivered = 0

    def __contains__(self, topic: object) -> bool:
        return topic in self.topics

    def add_writer(self, topic: str, node_name: str) -> None:
        self._writers[topic].append(node_name)

    def add_reader(self, topic: str, callback: OnValues, node_name: str,
                   priority: int = 50) -> None:
        """``callback(ns, values)``: the stamp [ns] and the published values (floats).
        Deliveries to readers of a higher ``priority`` run first."""
        queue = self._queues.get(priority)
        if queue is None:
            queue = self._queues[priority] = deque()
            self._order = [self._queues[p] for p in sorted(self._queues, reverse=True)]
        readers = self._readers[topic]
        readers.append((priority, queue, callback))
        readers.sort(key=lambda r: -r[0])
        self._names[topic].append(node_name)

    @property
    def queue(self) -> bool:
        """True while a delivery is waiting."""
        return any(self._order)

    def add_sink(self, topic: str, sink: OnValues, node_name: str) -> None:
        """``sink(ns, values)``: called during the publication, so it must only buffer (the
        recorder's hand-over to its bag writer, eha_analysis.bag_process)."""
        self._sinks[topic].append(sink)
        self._names[topic].append(node_name)

    def readers(self, topic: str) -> list[str]:
        """Node names of the in-process readers of ``topic``."""
        return list(self._names.get(topic, ()))

    def writers(self, topic: str) -> list[str]:
        return list(self._writers.get(topic, ()))

    def deliver(self, topic: str, ns: int, values: tuple[float, ...]) -> None:
        for sink in self._sinks[topic]:
            sink(ns, values)
        for _priority, queue, callback in self._readers[topic]:
            queue.append((callback, ns, values))

    def drain(self, deadline: float) -> int:
        """Run queued deliveries (and what they queue), highest priority first, until none
        is left or the monotonic time passes ``deadline``; -> number run."""
        order = self._order
        n = 0
        while True:
            for queue in order:
                if queue:
                    break
            else:
                break
            callback, ns, values = queue.popleft()
            callback(ns, values)
            n += 1
            if not n & 31 and time.monotonic() >= deadline:
                break
        self.delivered += n
        return n


class Writer:
    """The publisher of one sampled topic: raw CDR over DDS (``dds``: an rclpy publisher),
    signed with ``key`` (eha_common.topics), and, with ``intra``, the in-process readers."""

    #: in-process: how often [s] the count of DDS readers (other processes) is refreshed
    #: (asking costs about 1 us, a tenth of a step's publishing); the start barrier asks
    #: itself, so a reader it waits for gets every sample from step 0
    refresh_period = 5e-3

    def __init__(self, dds: Any, topic: str, key: bytes | None = None,
                 intra: IntraProcess | None = None, node_name: str = '', spool: Any = None,
                 lockstep: bool = True) -> None:
        self.dds = dds
        self.topic = topic
        self.key = key
        self.intra = intra if intra is not None and topic in intra else None
        if self.intra is not None:
            self.intra.add_writer(topic, node_name)
        #: eha_common.spool.SpoolWriter of this process (processes layout, recording): every
        #: sample goes to it as published, stamped with its log time (lockstep: the sample's
        #: stamp; real time: the system time)
        self.spool = spool
        self._wall_log = not lockstep
        self._dds_readers = 0
        self._refresh_at = 0.0

    def get_subscription_count(self) -> int:
        """Matched DDS readers plus in-process readers (what the start barrier counts)."""
        n: int = self.dds.get_subscription_count()
        self._dds_readers = n
        self._refresh_at = time.monotonic() + self.refresh_period
        return n + (len(self.intra.readers(self.topic)) if self.intra is not None else 0)

    def encode(self, t: float, values: Sequence[float]) -> bytes:
        """The serialized, signed sample stamped t [s]."""
        return T.encode_at(self.topic, int(round(t * 1e9)), values, self.key)

    def publish(self, t: float, values: Sequence[float]) -> None:
        """Publish the sample stamped t [s] with ``values`` (a sequence of floats)."""
        intra = self.intra
        if intra is None:
            ns = int(round(t * 1e9))
            data = T.encode_at(self.topic, ns, values, self.key)
            spool = self.spool
            if spool is not None:
                spool.add(self.topic, time.time_ns() if self._wall_log else ns, data)
            # DDS only for readers there are (as rclcpp's intra-process writers; with a
            # spool, a topic only the recorder read, /eha/reference, truth, the alarm, goes
            # nowhere else); the count is refreshed every refresh_period
            if time.monotonic() >= self._refresh_at:
                self._dds_readers = self.dds.get_subscription_count()
                self._refresh_at = time.monotonic() + self.refresh_period
            if self._dds_readers:
                self.dds.publish(data)
            return
        values = tuple(map(float, values))
        if time.monotonic() >= self._refresh_at:  # readers in other processes (as rclcpp)
            self._dds_readers = self.dds.get_subscription_count()
            self._refresh_at = time.monotonic() + self.refresh_period
        if self._dds_readers:
            self.dds.publish(self.encode(t, values))
        intra.deliver(self.topic, int(round(t * 1e9)), values)


def subscribe(node: Any, intra: IntraProcess | None, msg_type: Any, topic: str,
              on_data: Callable[[bytes], object], on_values: OnValues, profile: Any,
              priority: int = 50) -> Any:
    """Read ``topic`` for ``node``: in-process (``on_values(ns, values)``, at ``priority``)
    when a node of this process writes it, else a raw DDS subscription (``on_data(bytes)``),
    returned (None for an in-process reader)."""
    if intra is not None and topic in intra:
        intra.add_reader(topic, on_values, node.get_name(), priority)
        return None
    return node.create_subscription(msg_type, topic, on_data, profile, raw=True)


def finite(values: Iterable[float]) -> bool:
    """True when every value is finite (the check a DDS reader's decoder makes)."""
    return all(map(math.isfinite, values))
