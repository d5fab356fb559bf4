"""In-process delivery of the composed layout (eha_common.intra), without ROS: order,
priorities, bounded draining, the recorder's sinks, and what goes over DDS."""

import math
import time

import pytest
from eha_common.intra import IntraProcess, Writer, finite

from eha_common import topics as node_io


class FakeDDS:
    """Stands in for an rclpy publisher: counts publications, readers set by the test."""

    def __init__(self, readers=0):
        self.readers = readers
        self.sent = []
        self.asked = 0

    def get_subscription_count(self):
        self.asked += 1
        return self.readers

    def publish(self, data):
        self.sent.append(data)


@pytest.fixture
def encodes(monkeypatch):
    """The stamps of every sample a Writer serializes."""
    import eha_common.intra as intra
    calls = []
    real = intra.T.encode_at

    def counting(topic, ns, values, key=None):
        calls.append(ns)
        return real(topic, ns, values, key)
    monkeypatch.setattr(intra.T, 'encode_at', counting)
    return calls


def test_deliveries_run_in_priority_then_arrival_order_and_never_recurse():
    bus = IntraProcess([node_io.STATE, node_io.COMMAND])
    log = []
    depth = {'now': 0, 'max': 0}
    cmd = Writer(FakeDDS(), node_io.COMMAND, None, bus, 'force_loop')

    def reader(name, publish=False):
        def callback(ns, values):
            depth['now'] += 1
            depth['max'] = max(depth['max'], depth['now'])
            log.append((name, ns, values))
            if publish:
                cmd.publish(ns * 1e-9, (1.0, 2.0, 3.0, 4.0))
            depth['now'] -= 1
        return callback
    bus.add_reader(node_io.STATE, reader('observer'), 'observer', priority=50)
    bus.add_reader(node_io.STATE, reader('monitor'), 'monitor', priority=40)
    bus.add_reader(node_io.STATE, reader('force_loop', publish=True), 'force_loop', priority=60)
    bus.add_reader(node_io.COMMAND, reader('plant'), 'plant', priority=60)
    state = Writer(FakeDDS(), node_io.STATE, None, bus, 'plant')
    state.publish(0.002, (0.1, 0.2, 0.3))
    assert bus.queue
    assert bus.drain(time.monotonic() + 1.0) == 4
    assert not bus.queue
    # the critical path first: force loop, then the plant's command, then the others
    assert [e[0] for e in log] == ['force_loop', 'plant', 'observer', 'monitor']
    assert log[0][1] == 2_000_000 and log[0][2] == (0.1, 0.2, 0.3)
    assert log[1][2] == (1.0, 2.0, 3.0, 4.0)
    assert depth['max'] == 1            # a callback that publishes only queues
    assert bus.readers(node_io.STATE) == ['observer', 'monitor', 'force_loop']
    assert bus.writers(node_io.COMMAND) == ['force_loop']


def test_drain_stops_at_its_deadline_and_resumes_in_order():
    bus = IntraProcess([node_io.SIGMA1])
    seen = []
    bus.add_reader(node_io.SIGMA1, lambda ns, v: seen.append(ns), 'r')
    w = Writer(FakeDDS(), node_io.SIGMA1, None, bus, 'w')
    for k in range(100):
        w.publish(k * 1e-3, (float(k),))
    first = bus.drain(time.monotonic() - 1.0)        # already past: one slice only
    assert 0 < first < 100
    assert bus.drain(time.monotonic() + 1.0) == 100 - first
    assert seen == [k * 1_000_000 for k in range(100)]


def test_writer_encodes_only_for_dds_readers_and_sinks_get_the_values(encodes):
    bus = IntraProcess([node_io.SIGMA2, node_io.ALARM])
    dds = FakeDDS(readers=0)
    w = Writer(dds, node_io.SIGMA2, None, bus, 'matched_observer')
    bus.add_reader(node_io.SIGMA2, lambda ns, v: None, 'force_loop')
    got = []
    bus.add_sink(node_io.SIGMA2, lambda ns, v: got.append((ns, v)), 'recorder')
    w.publish(0.002, (6.0,))
    assert not encodes and not dds.sent        # nobody outside: no CDR at all
    assert got == [(2_000_000, (6.0,))]        # the recorder's sink, during the publication
    assert not bus.queue or bus.drain(time.monotonic() + 1) == 1
    # a reader in another process: published over DDS once the count is refreshed (the
    # start barrier's count refreshes it at once)
    dds.readers = 1
    assert w.get_subscription_count() == 1 + 2  # DDS + the two in-process readers
    w.publish(0.003, (7.0,))
    assert encodes == [3_000_000]
    assert node_io.decode_vector(node_io.SIGMA2, dds.sent[-1]) == (3_000_000, (7.0,))


def test_writer_refreshes_the_dds_count_at_its_period():
    bus = IntraProcess([node_io.SIGMA1])
    dds = FakeDDS(readers=0)
    w = Writer(dds, node_io.SIGMA1, None, bus, 'w')
    for k in range(1000):
        w.publish(k * 1e-3, (1.0,))
    assert dds.asked < 100          # not once per publication
    dds.readers = 1
    time.sleep(2 * Writer.refresh_period)
    w.publish(1.0, (1.0,))
    assert len(dds.sent) == 1


def test_without_intra_every_sample_goes_over_dds_to_the_readers_there_are():
    dds = FakeDDS(readers=1)
    w = Writer(dds, node_io.SIGMA1, None, None, 'w')
    w.publish(0.001, (1.0,))
    assert len(dds.sent) == 1
    assert node_io.decode_vector(node_io.SIGMA1, dds.sent[0]) == (1_000_000, (1.0,))
    other = IntraProcess([node_io.STATE])          # a bus that does not hold this topic
    w2 = Writer(dds, node_io.SIGMA1, None, other, 'w')
    assert w2.intra is None
    w2.publish(0.002, (2.0,))
    assert len(dds.sent) == 2
    # no reader matched (a topic only a spooling recorder reads): nothing is published, and
    # the count is asked once per refresh period, not per sample
    lone = FakeDDS(readers=0)
    w3 = Writer(lone, node_io.ALARM, None, None, 'w')
    for k in range(1000):
        w3.publish(k * 1e-3, (0.0,) * len(node_io.LAYOUTS[node_io.ALARM]))
    assert lone.sent == [] and lone.asked < 100


def test_a_spooling_writer_spools_every_sample_it_publishes(tmp_path):
    from eha_common.spool import SpoolMerge, SpoolWriter
    spool = SpoolWriter(tmp_path / 'force_loop.spool')
    dds = FakeDDS(readers=1)
    w = Writer(dds, node_io.COMMAND, None, None, 'w', spool=spool, lockstep=True)
    lone = FakeDDS(readers=0)
    w2 = Writer(lone, node_io.REFERENCE, None, None, 'w', spool=spool, lockstep=True)
    for k in range(3):
        w.publish(k * 1e-3, (k, 0.0, 0.0, 0.0))
        w2.publish(k * 1e-3, (0.0, k, 0.0, 0.0))
    spool.close()
    records = SpoolMerge(tmp_path).rest()
    # lockstep: the log time is the stamp; the bytes are what went over DDS
    assert [(t, ns) for t, ns, _ in records] == [
        (node_io.COMMAND, 0), (node_io.REFERENCE, 0), (node_io.COMMAND, 1_000_000),
        (node_io.REFERENCE, 1_000_000), (node_io.COMMAND, 2_000_000),
        (node_io.REFERENCE, 2_000_000)]
    assert [d for t, _, d in records if t == node_io.COMMAND] == dds.sent
    assert lone.sent == []


def test_finite_and_unknown_topics():
    assert finite((0.0, 1e300)) and not finite((0.0, math.nan)) and not finite((math.inf,))
    bus = IntraProcess([node_io.STATE])
    assert node_io.STATE in bus and node_io.COMMAND not in bus
    with pytest.raises(KeyError):
        bus.add_reader(node_io.COMMAND, lambda ns, v: None, 'x')
