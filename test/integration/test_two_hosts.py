"""``eha run --layout two-hosts`` (eha_bringup.netns): the processes layout over two network
namespaces joined by a veth pair. Lockstep gives a bag equal, value for value, to the
single-host ``processes`` run; the samples cross the link; every node runs in its host's
namespace; both namespaces and the veth pair are gone after the run, after an interrupt and
after a failed creation; without root the layout is refused with one line.

Needs root and ``ip netns`` (skipped otherwise, with the reason); CI runs as root."""

import contextlib
import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from eha_analysis.bag import load_bag

from eha_bringup import layouts, netns
from eha_common import blocks
from eha_common import topics as node_io

PROBLEM = netns.problem(probe=True)
needs_netns = pytest.mark.skipif(PROBLEM is not None, reason=f'two-hosts: {PROBLEM}')

DURATION = 4.0
STEPS = int(round(DURATION / 1e-3))
#: one scenario with every stage that could make two runs differ: the realistic profile's
#: seeded noise and model mismatch, and the leak of case2 brought into the run
SCENARIO = ('--controller', 'proposed', '--trajectory', 'vfs', '--case', 'case2',
            '--profile', 'realistic', '--seed', '3', '--set', 'fault.t0=2.0')
_LINK = re.compile(r'^link: host A sent (\d+) bytes in \d+ packets, received (\d+) bytes',
                   re.MULTILINE)


def eha(*args, timeout=600, **kwargs):
    return subprocess.Popen([sys.executable, '-m', 'eha_bringup.cli', *map(str, args)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            env=os.environ.copy(), start_new_session=True, **kwargs)


def kill(proc):
    """End a bringup that did not end by itself: SIGINT (it stops its nodes and removes its
    namespaces), else SIGKILL, then every process left in its namespaces and the namespaces."""
    if proc.poll() is None:
        proc.send_signal(signal.SIGINT)
        try:
            proc.wait(90)
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
    for name in netns.ours(proc.pid):
        if name.startswith('eha-'):
            pids = subprocess.run(['ip', 'netns', 'pids', name], capture_output=True,
                                  text=True).stdout.split()
            for pid in map(int, pids):
                with contextlib.suppress(ProcessLookupError):
                    os.kill(pid, signal.SIGKILL)
    netns.remove_stale()


def finish(proc, timeout=600):
    try:
        out, err = proc.communicate(timeout=timeout)
    except subprocess.TimeoutExpired:
        kill(proc)
        out, err = proc.communicate()
        pytest.fail(f'eha run did not end in {timeout} s:\n{err[-3000:]}')
    return proc.returncode, out, err


def run_layout(layout, bags):
    proc = eha('run', *SCENARIO, '--layout', layout, '--duration', DURATION, '--quiet',
               '--bags-dir', bags, '--bag', layout)
    code, out, err = finish(proc)
    return proc.pid, code, out, err


@pytest.fixture(scope='module')
def runs(tmp_path_factory):
    """The two-hosts run and the processes run of SCENARIO: {layout: (pid, code, out, err)}."""
    if PROBLEM is not None:
        pytest.skip(f'two-hosts: {PROBLEM}')
    bags = tmp_path_factory.mktemp('bags')
    out = {lay: run_layout(lay, bags) for lay in (netns.LAYOUT, 'processes')}
    out['bags'] = bags
    return out


@needs_netns
def test_two_hosts_exits_0_and_leaves_no_namespace_or_veth(runs):
    pid, code, out, err = runs[netns.LAYOUT]
    assert code == 0, err[-3000:]
    assert netns.ours(pid) == set(), 'namespaces or veth ends of the run are left'
    listed = subprocess.run(['ip', 'netns', 'list'], capture_output=True, text=True).stdout
    assert f'eha-{pid}-' not in listed, listed
    links = subprocess.run(['ip', 'link'], capture_output=True, text=True).stdout
    assert f'eha{pid}-' not in links, links


@needs_netns
def test_bag_equals_the_processes_run_value_for_value(runs):
    for layout in (netns.LAYOUT, 'processes'):
        assert runs[layout][1] == 0, (layout, runs[layout][3][-3000:])
    two = load_bag(runs['bags'] / netns.LAYOUT)
    one = load_bag(runs['bags'] / 'processes')
    assert two.custom_data.get('layout') == netns.LAYOUT
    for topic in node_io.SAMPLED_TOPICS:
        a, b = two.series[topic], one.series[topic]
        assert len(a['t']) == STEPS, topic
        assert set(a) == set(b), topic
        for name in a:
            assert np.array_equal(a[name], b[name]), f'{topic} {name} differs'
    # the run did something worth comparing: the leak started and the piston moved
    truth = two.series[node_io.TRUTH]
    assert truth['fault_active'][-1] == 1.0 and truth['fault_active'][0] == 0.0
    assert np.ptp(two.series[node_io.STATE]['z']) > 1e-3


@needs_netns
def test_the_samples_crossed_the_link(runs):
    """Host A's veth end carried the state and command to host B and host B's outputs back
    (with shared memory or localhost between the hosts it would carry discovery only)."""
    _, code, out, _ = runs[netns.LAYOUT]
    assert code == 0
    m = _LINK.search(out)
    assert m, out
    sent, received = int(m.group(1)), int(m.group(2))
    # each step: the state and truth to host B's readers, the command to the matched
    # observer, the monitor and the recorder; back: sigma2 and the desired force (> 100 B
    # of CDR each)
    assert sent > STEPS * 5 * 100, sent
    assert received > STEPS * 2 * 100, received


def _netns_inode(name):
    return os.stat(f'/run/netns/{name}').st_ino


def _node_processes(parent):
    """{node name: pid} of the node processes ``parent`` started, once each has replaced
    its ``ip netns exec`` with the node."""
    out = {}
    for pid in filter(str.isdigit, os.listdir('/proc')):
        try:
            cmd = Path(f'/proc/{pid}/cmdline').read_bytes().split(b'\0')
            stat = Path(f'/proc/{pid}/stat').read_text()
        except OSError:
            continue
        ppid = int(stat.rsplit(')', 1)[1].split()[1])
        if ppid != parent or cmd[0].endswith(b'ip'):
            continue
        for arg in cmd:
            if arg.startswith(b'__node:='):
                out[arg.split(b'=', 1)[1].decode()] = int(pid)
    return out


@needs_netns
def test_every_node_on_its_host_and_an_interrupt_removes_both_namespaces(tmp_path):
    proc = eha('run', *SCENARIO, '--layout', netns.LAYOUT, '--duration', 30, '--quiet',
               '--bags-dir', tmp_path, '--bag', 'interrupted')
    expected = {b.name for b in blocks.BLOCKS} | {'recorder'}
    try:
        end = time.monotonic() + 120
        nodes = {}
        while time.monotonic() < end and proc.poll() is None:
            nodes = _node_processes(proc.pid)
            if set(nodes) == expected:
                break
            time.sleep(0.2)
        assert set(nodes) == expected, (nodes, proc.poll())
        names = sorted(n for n in netns.ours(proc.pid) if n.startswith('eha-'))
        assert len(names) == 2, names
        where = {'a': _netns_inode(names[0]), 'b': _netns_inode(names[1])}
        for node, pid in nodes.items():
            inode = os.stat(f'/proc/{pid}/ns/net').st_ino
            assert inode == where[layouts.host_of(node)], f'{node} not on its host'
            env = Path(f'/proc/{pid}/environ').read_bytes().split(b'\0')
            assert b'ROS_AUTOMATIC_DISCOVERY_RANGE=SUBNET' in env, node
            assert b'FASTDDS_BUILTIN_TRANSPORTS=UDPv4' in env, node
            assert b'_ROS_WHEELS_BOOTSTRAP_COMPLETE=1' in env, node
        time.sleep(2.0)
        proc.send_signal(signal.SIGINT)
        code, _, err = finish(proc, timeout=180)
    finally:
        kill(proc)
    assert code == 130, err[-3000:]
    assert netns.ours(proc.pid) == set()
    for node, pid in nodes.items():
        assert not Path(f'/proc/{pid}').exists() or \
            'Z' in Path(f'/proc/{pid}/stat').read_text().rsplit(')', 1)[1].split()[0], \
            f'{node} still runs'


@needs_netns
def test_a_node_killed_on_host_b_fails_the_run_and_removes_both_namespaces(tmp_path):
    proc = eha('run', *SCENARIO, '--layout', netns.LAYOUT, '--duration', 30, '--quiet',
               '--bags-dir', tmp_path, '--bag', 'failed')
    try:
        end = time.monotonic() + 120
        nodes = {}
        while time.monotonic() < end and proc.poll() is None and 'position_loop' not in nodes:
            nodes = _node_processes(proc.pid)
            time.sleep(0.2)
        assert 'position_loop' in nodes, (nodes, proc.poll())
        assert len(netns.ours(proc.pid)) == 2
        time.sleep(2.0)
        os.kill(nodes['position_loop'], signal.SIGKILL)
        code, _, err = finish(proc, timeout=180)
    finally:
        kill(proc)
    assert code == 1, err[-3000:]
    assert 'position_loop exited with -9' in err, err[-3000:]
    assert netns.ours(proc.pid) == set()


@needs_netns
def test_a_failed_creation_removes_what_it_made_and_nothing_else():
    link = netns.new_link()
    subprocess.run(['ip', 'netns', 'add', link.b.netns], check=True)   # not this call's
    try:
        with pytest.raises(RuntimeError, match='cannot create the two-hosts network'):
            netns.create(link)
        assert link.a.netns not in netns.namespaces()
        assert link.b.netns in netns.namespaces()      # the one it did not make stays
        assert link.a.dev not in netns.links() and link.b.dev not in netns.links()
    finally:
        subprocess.run(['ip', 'netns', 'delete', link.b.netns])


@needs_netns
def test_a_killed_bringups_namespaces_are_removed_by_the_next_run():
    dead = subprocess.Popen(['true'])
    dead.wait()
    link = netns.create(netns.new_link(pid=dead.pid))
    try:
        assert netns.ours(dead.pid) == {link.a.netns, link.b.netns}
        assert set(netns.remove_stale()) >= {link.a.netns, link.b.netns}
        assert netns.ours(dead.pid) == set()
    finally:
        netns.remove(link)


def test_without_root_refused_with_one_line(monkeypatch, capsys, tmp_path):
    from eha_bringup import cli
    monkeypatch.setattr(os, 'geteuid', lambda: 1000)
    before = set(Path('/tmp').glob('eha-*'))
    code = cli.main(['run', '--layout', netns.LAYOUT, '--duration', '1', '--quiet',
                     '--bags-dir', str(tmp_path)])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2
    assert len(err) == 1 and err[0].startswith('eha run: error: the two-hosts layout needs '
                                               'root'), err
    assert set(Path('/tmp').glob('eha-*')) == before      # nothing was started
    assert list(tmp_path.iterdir()) == []
