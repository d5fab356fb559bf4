"""Local recording of the processes layout (eha_common.spool): what a node appends, what the
recorder reads back as the files grow, and the one log-time order it merges them into."""

import random

from eha_common.spool import RECORD, SpoolMerge, SpoolReader, SpoolWriter, clock_message
from rclpy.serialization import serialize_message
from rosgraph_msgs.msg import Clock

from eha_common import qos
from eha_common import topics as node_io


def test_records_read_back_as_written_also_while_the_file_grows(tmp_path):
    path = tmp_path / 'plant.spool'
    w = SpoolWriter(path)
    r = SpoolReader(path)
    data = [node_io.encode_state(k * 1e-3, k, 0.0, 0.0) for k in range(5)]
    for k in range(3):
        w.add(node_io.STATE, k * 10, data[k])
    w._file.flush()
    # a record cut in half (what a reader can see of a writer's buffer) waits for the rest
    with open(path, 'ab') as f:
        f.write(RECORD.pack(0, 30, len(data[3])) + data[3][:7])
    assert r.read() == [(node_io.STATE, k * 10, data[k]) for k in range(3)]
    assert r.read() == []
    with open(path, 'ab') as f:
        f.write(data[3][7:])
    assert r.read() == [(node_io.STATE, 30, data[3])]
    assert r.count == 4 and r.last_ns == 30


def test_an_existing_spool_is_refused(tmp_path):
    SpoolWriter(tmp_path / 'x.spool').close()
    try:
        SpoolWriter(tmp_path / 'x.spool')
    except FileExistsError:
        return
    raise AssertionError('an existing spool file was overwritten')


def test_merge_is_in_log_time_order_and_holds_back_what_a_slower_file_may_precede(tmp_path):
    rng = random.Random(3)
    writers = {n: SpoolWriter(tmp_path / f'{n}.spool') for n in ('a', 'b', 'c')}
    times = {n: sorted(rng.sample(range(10_000), 300)) for n in writers}
    merge = SpoolMerge(tmp_path)
    out = []
    for i in range(300):
        for n, w in writers.items():
            w.add(node_io.SIGMA1, times[n][i], node_io.encode_vector(node_io.SIGMA1, 0, (i,)))
        if i % 37 == 0:
            for w in writers.values():
                w._file.flush()
            got = merge.poll()
            # nothing out of order, nothing later than the slowest file's newest record
            assert all(ns <= min(t[i] for t in times.values()) for _, ns, _ in got)
            out += got
    for w in writers.values():
        w.close()
    out += merge.rest()
    ns = [r[1] for r in out]
    assert ns == sorted(ns) and len(ns) == 900
    assert sorted(ns) == sorted(t for v in times.values() for t in v)


def test_a_file_that_stops_growing_no_longer_holds_the_others_back(tmp_path):
    dead = SpoolWriter(tmp_path / 'dead.spool')
    live = SpoolWriter(tmp_path / 'live.spool')
    dead.add(node_io.ALARM, 5, b'x')
    dead.close()
    merge = SpoolMerge(tmp_path, idle=3)
    got = []
    for k in range(10):
        live.add(node_io.STATE, 10 + k, b'y')
        live._file.flush()
        got += merge.poll()
    assert [ns for _, ns, _ in got][:2] == [5, 10] and len(got) >= 8
    live.close()


def test_clock_message_is_what_rclpy_serializes():
    for t in (0.0, 0.01, 12.345, 1000.001):
        ns = int(round(t * 1e9))
        assert clock_message(ns) == serialize_message(Clock(clock=qos.stamp_of(t)))


def test_a_lagging_merge_reads_the_files_in_step(tmp_path):
    """A file with small records (more log time per byte) is not read far past one with big
    records: what a lagging merge holds stays bounded (it grew by the lag before)."""
    big = SpoolWriter(tmp_path / 'plant.spool')
    small = SpoolWriter(tmp_path / 'fault_monitor.spool')
    for k in range(30000):                     # 30 s of log time at 1 kHz
        big.add(node_io.STATE, k * 1_000_000, b'x' * 400)
        small.add(node_io.ALARM, k * 1_000_000, b'y' * 20)
    big.close()
    small.close()
    merge = SpoolMerge(tmp_path)
    merge.read_bytes = 1 << 16          # 0.15 s of the big file, 1.9 s of the small one
    out = []
    for _ in range(400):
        out += merge.poll()
        held = len(merge._pending)
        assert held <= 3000, held       # (it grew by 1.75 s of the small file per poll)
    out += merge.rest()
    assert len(out) == 60000 and [r[1] for r in out] == sorted(r[1] for r in out)


def test_a_closed_file_says_what_its_writer_published_and_a_dead_writers_file_does_not(
        tmp_path):
    closed = SpoolWriter(tmp_path / 'closed.spool')
    died = SpoolWriter(tmp_path / 'died.spool')
    for k in range(7):
        closed.add(node_io.STATE, k, b's')
        if k % 2:
            closed.add(node_io.ALARM, k, b'a')
        died.add(node_io.SIGMA1, k, b'x')
    closed.close()
    died._file.flush()        # killed: what it wrote is there, no end record
    merge = SpoolMerge(tmp_path)
    records = merge.rest()
    # the end record is not a sample
    assert sorted(t for t, _, _ in records) == sorted(
        [node_io.STATE] * 7 + [node_io.ALARM] * 3 + [node_io.SIGMA1] * 7)
    assert merge.readers[tmp_path / 'closed.spool'].published == {
        node_io.STATE: 7, node_io.ALARM: 3}
    assert merge.published() is None             # the dead writer's count is unknown
    died.close()
    merge.rest()
    assert merge.published() == {node_io.STATE: 7, node_io.ALARM: 3, node_io.SIGMA1: 7}
