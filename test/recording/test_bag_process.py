"""The composed recorder's bag writer process (eha_analysis.bag_process): what it writes
equals what the writers publish, in order; it survives its parent; errors reach the parent."""

import os
import signal
import subprocess
import sys
import time
import uuid

import pytest
import yaml
from eha_analysis.bag_process import BagProcess

from eha_analysis import bag as bagmod
from eha_common import topics as node_io

KEY = '11' * 16
TOPICS = {node_io.STATE: node_io.JOINT_STATE, node_io.COMMAND: node_io.JOINT_STATE,
          node_io.CLOCK: node_io.CLOCK_TYPE}


@pytest.fixture
def run_key(monkeypatch):
    monkeypatch.setenv(node_io.KEY_ENV, KEY)
    return node_io.run_key(KEY)


def _feed(w, steps, key):
    """Steps of state + command as in-process samples, a raw /clock every 10 steps; returns
    what the recorder keeps of what a DDS reader would have received, in order."""
    sent = []
    clock = w.connections[node_io.CLOCK]
    for k in range(steps):
        ns = k * 1_000_000
        state = (0.001 * k, -0.5, 100.0 + k)
        command = (0.1 * k, 1e-3, 2.0, 3.0)
        w.add_sample(node_io.STATE, ns, state)
        w.add_sample(node_io.COMMAND, ns, command)
        # what a recorder keeps of the published (signed) sample: its tag blanked
        sent += [(t, node_io.codec(t).unsigned(node_io.encode_at(t, ns, v, key)))
                 for t, v in ((node_io.STATE, state), (node_io.COMMAND, command))]
        if k % 10 == 9:
            raw = bytes(range(k % 7, k % 7 + 12))       # any payload: written as it came
            w.write_batch([(clock, raw)], ns)
            sent.append((node_io.CLOCK, raw))
    return sent


def _read(path):
    from mcap.reader import make_reader
    with open(next(path.glob('*.mcap')), 'rb') as f:
        reader = make_reader(f)
        return [(ch.topic, bytes(m.data))
                for _, ch, m in reader.iter_messages(log_time_order=False)]


def test_the_child_writes_what_the_writers_publish_in_order(tmp_path, run_key):
    path = tmp_path / 'b'
    w = BagProcess(path, TOPICS, flush_period=0.05, custom_data={'controller': 'proposed'})
    sent = _feed(w, 500, run_key)
    w.close()
    got = _read(path)
    assert got == sent               # byte for byte: the same encoding, the tag blanked
    assert all(d[16:16 + node_io.TAG_LEN] == node_io.BLANK_TAG.encode()
               for t, d in got if t != node_io.CLOCK)
    counts = bagmod.message_counts(path)
    assert counts[node_io.STATE] == counts[node_io.COMMAND] == 500
    assert counts[node_io.CLOCK] == 50
    assert w.counts() == {node_io.STATE: 500, node_io.COMMAND: 500, node_io.CLOCK: 50}
    meta = yaml.safe_load((path / 'metadata.yaml').read_text())
    assert meta['rosbag2_bagfile_information']['custom_data'] == {'controller': 'proposed'}
    with pytest.warns(bagmod.BagWarning, match='partial bag'):   # only three topics
        data = bagmod.load_bag(path)
    assert list(data.series[node_io.COMMAND]['u'][:3]) == [0.0, 0.1, 0.2]


def test_counts_are_acknowledged_while_running(tmp_path, run_key):
    w = BagProcess(tmp_path / 'b', TOPICS)
    _feed(w, 100, run_key)
    w.send(0)
    end = time.monotonic() + 10
    while w.counts()[node_io.STATE] < 100 and time.monotonic() < end:
        time.sleep(0.01)
    assert w.counts()[node_io.STATE] == 100
    w.close()


def test_a_killed_parent_leaves_a_finalised_bag(tmp_path):
    """SIGKILL of the process that holds the BagProcess: the child sees its input end and
    finalises the bag with everything it received."""
    path = tmp_path / 'orphan'
    code = (
        'import os, sys, time\n'
        'from eha_analysis.bag_process import BagProcess\n'
        'from eha_common import topics as T\n'
        f'w = BagProcess({str(path)!r}, {{T.STATE: T.JOINT_STATE}})\n'
        'for k in range(300):\n'
        '    w.add_sample(T.STATE, k * 1000000, (1.0, 2.0, 3.0))\n'
        'w.send(0)\n'
        'print(w._proc.pid, flush=True)\n'
        'time.sleep(60)\n')
    parent = subprocess.Popen([sys.executable, '-c', code], stdout=subprocess.PIPE, text=True,
                              start_new_session=True)
    try:
        child_pid = int(parent.stdout.readline())
        os.kill(parent.pid, signal.SIGKILL)
        parent.wait(10)
        end = time.monotonic() + 20
        while time.monotonic() < end:
            try:
                os.kill(child_pid, 0)
            except ProcessLookupError:
                break
            time.sleep(0.05)
        else:
            os.kill(child_pid, signal.SIGKILL)
            pytest.fail('the bag writer process outlived its parent')
    finally:
        if parent.poll() is None:
            os.killpg(parent.pid, signal.SIGKILL)
            parent.wait()
    assert bagmod.message_counts(path)[node_io.STATE] == 300     # finalised: from its summary
    with pytest.warns(bagmod.BagWarning, match='partial bag'):   # only /eha/state
        assert len(bagmod.load_bag(path).series[node_io.STATE]['z']) == 300


@pytest.mark.parametrize('collect', [True, False], ids=['replies-collected', 'send-only'])
def test_refusals_and_write_errors_reach_the_parent(tmp_path, collect):
    """A full disk is reported as such whether the parent reads the child's replies between
    batches or only sends, so that it learns of the error by the pipe breaking under its
    next send, after the child sent the error and ended."""
    busy = tmp_path / 'busy'
    busy.mkdir()
    (busy / 'x').write_text('')
    with pytest.raises(bagmod.BagError, match='not empty'):
        BagProcess(busy, TOPICS)
    if os.geteuid() != 0:
        pytest.skip('mounting a tmpfs needs root')
    mnt = tmp_path / 'tiny'
    mnt.mkdir()
    r = subprocess.run(['mount', '-t', 'tmpfs', '-o', 'size=200k', 'tmpfs', str(mnt)],
                       capture_output=True, text=True)
    if r.returncode != 0:
        pytest.skip(f'mount -t tmpfs not permitted here: {r.stderr.strip()}')
    try:
        w = BagProcess(mnt / f'b_{uuid.uuid4().hex[:6]}', TOPICS, flush_period=0.01)
        with pytest.raises(bagmod.BagError, match='disk full'):
            for k in range(200000):
                w.add_sample(node_io.STATE, k * 1_000_000, (1.0, 2.0, 3.0))
                if k % 100 == 99:
                    w.send(k)
                    if collect:
                        w.counts()
                    time.sleep(0.001)
        w.close()       # no second error
        assert w.error is not None
    finally:
        subprocess.run(['umount', '-l', str(mnt)], capture_output=True)
