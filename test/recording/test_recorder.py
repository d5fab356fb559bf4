"""The recorder node against a synthetic 1 kHz publisher: exact counts, SIGINT, SIGKILL."""

import signal
import sys
import time

import pytest
import yaml
from conftest import HERE

from eha_analysis import bag as bagmod
from eha_analysis import bag_writer

SEVEN = ['/eha/state', '/eha/reference', '/eha/plant/truth', '/eha/observer/sigma1',
         '/eha/observer/sigma2', '/eha/position_loop/desired_force', '/eha/force_loop/command',
         '/eha/monitor/alarm']   # (eight since the fault monitor, docs/faults.md)


def start_recorder(procs, path, *extra):
    return procs.start([sys.executable, '-m', 'eha_bringup.recorder_node', '--ros-args',
                        '-p', f'bag_path:={path}', *extra])


def start_publisher(procs, n, topics, rate=1000):
    import subprocess
    return procs.start([sys.executable, str(HERE / 'synthetic_publisher.py'), str(n), str(rate),
                        *topics], stdin=subprocess.PIPE)


def wait_line(proc, word, timeout):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        line = proc.stdout.readline()
        if word in line:
            return line
        if not line and proc.poll() is not None:
            break
    raise AssertionError(f'{word!r} not seen (rc={proc.poll()})')


def meta_counts(path):
    info = yaml.safe_load((path / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    return {t['topic_metadata']['name']: t['message_count']
            for t in info['topics_with_message_count']}


def wait_for(cond, timeout, what):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if cond():
            return
        time.sleep(0.05)
    raise AssertionError(f'timed out waiting for {what}')


def test_records_every_message_then_sigint_finalizes(tmp_path, procs):
    n = 3000  # 3 s at 1 kHz on all seven sampled topics: 7 kHz
    path = tmp_path / 'rec'
    rec = start_recorder(procs, path)
    pub = start_publisher(procs, n, SEVEN)
    wait_line(pub, 'done', 90)
    wait_for(lambda: sum(meta_counts(path).values()) >= len(SEVEN) * n, 30, 'all messages on disk')
    rec.send_signal(signal.SIGINT)
    out, err = rec.communicate(timeout=30)
    assert rec.returncode == 0, err
    pub.stdin.close()
    expected = {t: n for t in SEVEN} | {'/clock': 0, '/diagnostics': 0}
    assert meta_counts(path) == expected
    info = yaml.safe_load((path / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    assert info['storage_identifier'] == 'mcap' and info['version'] == 8
    mcap_file = path / 'rec.mcap'
    assert mcap_file.read_bytes().endswith(bagmod.MCAP_MAGIC)
    for reader in ('rosbags', 'mcap'):
        counts = bagmod.count_messages(path, reader=reader)
        assert counts == {t: n for t in SEVEN}
        data = bagmod.load_bag(path, reader=reader)
        assert data.finalized and data.missing == []
        for topic in SEVEN:
            t = data.series[topic]['t']
            assert t == pytest.approx([k / 1000 for k in range(n)], abs=1e-12)
    # schemas: ros2msg, cdr
    from mcap.reader import make_reader
    with open(mcap_file, 'rb') as f:
        summary = make_reader(f).get_summary()
    assert {s.encoding for s in summary.schemas.values()} == {'ros2msg'}
    assert {c.message_encoding for c in summary.channels.values()} == {'cdr'}
    assert summary.statistics.message_count == len(SEVEN) * n


def test_refuses_to_overwrite(tmp_path, procs):
    path = tmp_path / 'exists'
    path.mkdir()
    (path / 'x').write_text('')       # an empty directory is a claimed bag: accepted
    rec = start_recorder(procs, path)
    out, err = rec.communicate(timeout=30)
    assert rec.returncode == 2
    assert 'exists already' in err and str(path) in err


def test_sigkill_leaves_a_readable_bag(tmp_path, procs):
    n = 6000
    topics = SEVEN[:3]
    path = tmp_path / 'killed'
    rec = start_recorder(procs, path, '-p', 'flush_period:=0.2')
    pub = start_publisher(procs, n, topics)
    wait_for(lambda: (path / 'metadata.yaml').exists()
             and sum(meta_counts(path).values()) > 0, 60, 'first flush')
    time.sleep(1.0)
    rec.send_signal(signal.SIGKILL)
    rec.communicate(timeout=10)
    assert rec.returncode == -signal.SIGKILL
    pub.stdin.close()
    on_disk = meta_counts(path)
    assert 0 < on_disk['/eha/state'] < n
    assert not (path / 'killed.mcap').read_bytes().endswith(bagmod.MCAP_MAGIC)
    got = []
    for reader in ('rosbags', 'mcap'):
        with pytest.warns(bagmod.BagWarning, match='not finalized'):
            data = bagmod.load_bag(path, reader=reader)
        assert not data.finalized
        for topic in topics:
            m = data.counts[topic]
            assert m >= on_disk[topic]  # everything metadata.yaml promised is readable
            assert data.series[topic]['t'] == pytest.approx([k / 1000 for k in range(m)],
                                                            abs=1e-12)
        got.append({t: data.counts[t] for t in topics})
    assert got[0] == got[1]
    # repair() writes a finalized copy that the stock readers open directly
    fixed = tmp_path / 'fixed'
    counts = bag_writer.repair(path, fixed)
    assert {t: counts[t] for t in topics} == got[0]
    from rosbags.rosbag2 import Reader
    with Reader(fixed) as reader:
        assert {c.topic: c.msgcount for c in reader.connections if c.msgcount} == got[0]
