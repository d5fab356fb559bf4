"""Republish a recorded bag: the raw CDR messages with their recorded timing.

Messages go out in log-time order, each at start + (log_time - first_log_time) / rate, read
chunk by chunk as they go (memory independent of the bag's length), from one
publisher per topic (the recorded type; reliable, transient-local, which matches volatile and
transient-local subscribers alike, deep queue so a subscriber that keeps up receives every
message). ``clock=True`` also publishes ``rosgraph_msgs/Clock`` with the
recorded log time before each message whose time advanced (the recorded /clock topic is then
skipped, so there is one source of time).

Signatures. A bag keeps every sample with its tag blanked (the recorder checks the tag on
receipt; the run's key dies with the run: docs/scale.md), so with a run key (``key``:
``EHA_RUN_KEY`` of the run the replay feeds, eha_common.topics) every sample of a sampled
topic in the nodes' own layout is signed again with that key before it goes out
(:func:`signed`; stamp and values unchanged): keyed nodes accept it as their own run's.
Without a key the samples go out as recorded (nodes without a key check nothing).
"""

from __future__ import annotations

import os
import time
from collections.abc import Callable, Iterable, Iterator, Sequence
from typing import Any

from eha_analysis.series import NotStreamable
from eha_analysis.stream import BagStream
from rclpy.duration import Duration
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock

from eha_analysis import bag as bagmod
from eha_common import qos
from eha_common import topics as node_io

REPLAY_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=20000,
                        reliability=ReliabilityPolicy.RELIABLE,
                        durability=DurabilityPolicy.TRANSIENT_LOCAL)


#: a recorded message: (topic, msgtype, log time [ns], raw CDR)
Message = tuple[str, str, int, bytes]


class Messages:
    """A bag's (topic, msgtype, log_time_ns, raw) in log-time order, read anew, chunk by
    chunk, at every iteration (eha_analysis.stream: memory independent of the bag's length;
    a bag that cannot be streamed so goes through rosbags' reader). ``topics``: {topic:
    msgtype} of the messages it yields, known before the first."""

    def __init__(self, path: str | os.PathLike[str],
                 topics: Sequence[str] | None = None) -> None:
        self.bag = bagmod.open_bag(path)
        self._wanted = topics
        self._stream = BagStream
        self.topics = self._topics()
        if not self.topics:
            what = f' on {", ".join(topics)}' if topics else ''
            raise bagmod.BagError(f'{self.bag.path}: no messages{what} to replay')

    def _topics(self) -> dict[str, str]:
        types: dict[str, str] = {}
        counts = self.bag.metadata_counts() if self.bag.finalized else None
        meta = {t['topic_metadata']['name']: t['topic_metadata']['type']
                for t in (self.bag.metadata or {}).get('topics_with_message_count') or []}
        if counts is not None and meta:
            types = {t: meta[t] for t, n in counts.items() if n > 0 and t in meta}
        else:                                   # count them (one streaming pass)
            for topic, msgtype, _t, _d in self:
                types.setdefault(topic, msgtype)
        if self._wanted is not None:
            types = {t: m for t, m in types.items() if t in set(self._wanted)}
        return types

    def __iter__(self) -> Iterator[Message]:
        try:
            yield from self._stream(self.bag.path).raw(self._wanted)
        except NotStreamable:
            yield from bagmod.iter_raw(self.bag, self._wanted)


def signed(topic: str, data: bytes, key: bytes | None) -> bytes:
    """The recorded sample ``data`` of ``topic`` signed with ``key`` (its stamp and values
    as recorded, whatever tag it had), or ``data`` unchanged without a key, on a topic
    without a tag or in another encoding than the nodes' own layout."""
    if key is None or topic not in node_io.SAMPLED_TOPICS:
        return data
    hit = node_io.fixed_layout(topic, data)
    if hit is None:
        return data
    return node_io.encode_at(topic, hit[0], hit[1], key)


def load_messages(path: str | os.PathLike[str],
                  topics: Sequence[str] | None = None) -> Messages:
    """The messages of a bag to replay (:class:`Messages`); BagError if unusable or empty."""
    return Messages(path, topics)


def replay(node: Any, messages: Iterable[Message], *, rate: float = 1.0, clock: bool = False,
           loop: bool = False, wait_subscribers: float = 0.0,
           should_stop: Callable[[], bool] = lambda: False,
           on_progress: Callable[[int], None] | None = None,
           key: bytes | None = None) -> int:
    """Publish ``messages`` from ``node``, the samples signed with ``key`` (:func:`signed`;
    None: as recorded); returns the number of messages published."""
    if rate <= 0:
        raise ValueError('rate must be > 0')
    types: dict[str, str] | None = getattr(messages, 'topics', None)
    if types is None:                           # a list of messages
        types = {}
        for topic, msgtype, _t, _data in messages:
            types.setdefault(topic, msgtype)
    pubs = {}
    for topic, msgtype in types.items():
        if clock and topic == node_io.CLOCK:
            continue
        profile = qos.CLOCK_QOS if topic == node_io.CLOCK else REPLAY_QOS
        pubs[topic] = node.create_publisher(qos.message_type(msgtype), topic, profile)
    clock_pub = node.create_publisher(Clock, node_io.CLOCK, qos.CLOCK_QOS) if clock else None
    if wait_subscribers > 0:
        deadline = time.monotonic() + wait_subscribers
        while (any(p.get_subscription_count() < 1 for p in pubs.values())
               and time.monotonic() < deadline and not should_stop()):
            time.sleep(0.02)
    sent = 0
    t0 = None
    while True:
        start = time.monotonic()
        last_clock = None
        for topic, _msgtype, stamp, data in messages:
            if should_stop():
                return sent
            if clock and topic == node_io.CLOCK:
                continue
            if t0 is None:
                t0 = stamp
            delay = start + (stamp - t0) * 1e-9 / rate - time.monotonic()
            if delay > 0.0005:
                time.sleep(delay)
            if clock_pub is not None and stamp != last_clock:
                msg = Clock()
                msg.clock.sec, msg.clock.nanosec = divmod(stamp, 1_000_000_000)
                clock_pub.publish(msg)
                last_clock = stamp
            pubs[topic].publish(signed(topic, data, key))
            sent += 1
            if on_progress is not None:
                on_progress(sent)
        if not loop:
            break
    for pub in pubs.values():  # reliable delivery of the tail before the node goes away
        pub.wait_for_all_acked(Duration(seconds=5.0))
    return sent
