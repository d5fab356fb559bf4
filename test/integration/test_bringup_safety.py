"""The bringup under trouble (issue #11): two runs with one bag name, a full disk, a node
that dies during the run (real time: reported at once, the run goes on; lockstep: the run
stops at once), the nodes' warnings echoed to the console, throttled."""

import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from system_runs import tmpfs


def _popen(*args):
    return subprocess.Popen([sys.executable, '-m', 'eha_bringup.cli', *map(str, args)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            env=os.environ.copy())


def eha(*args, timeout=300):
    return subprocess.run([sys.executable, '-m', 'eha_bringup.cli', *map(str, args)],
                          capture_output=True, text=True, timeout=timeout, env=os.environ.copy())


def _children(pid):
    """{pid: cmdline} of the processes whose parent is ``pid``."""
    out = {}
    for p in filter(str.isdigit, os.listdir('/proc')):
        try:
            stat = Path(f'/proc/{p}/stat').read_text()
            ppid = int(stat.rsplit(')', 1)[1].split()[1])
            if ppid == pid:
                out[int(p)] = Path(f'/proc/{p}/cmdline').read_bytes().replace(b'\0', b' ').decode()
        except (OSError, ValueError, IndexError):
            continue
    return out


def _wait_child(pid, needle, timeout=30.0):
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        for child, cmd in _children(pid).items():
            if needle in cmd:
                return child
        time.sleep(0.05)
    raise AssertionError(f'no child process {needle} of {pid}')


def _sim_time(stdout):
    m = re.search(r': ([0-9.]+) s sim in ([0-9.]+) s wall', stdout)
    assert m, stdout
    return float(m.group(1))


def test_two_runs_with_one_bag_name(tmp_path):
    procs = [_popen('run', '--bags-dir', tmp_path, '--bag', 'same', '--duration', '2',
                    '--quiet', '--controller', 'dbc') for _ in range(2)]
    t0 = time.monotonic()
    ended = {}
    while len(ended) < 2 and time.monotonic() - t0 < 300:
        for i, p in enumerate(procs):
            if i not in ended and p.poll() is not None:
                ended[i] = time.monotonic() - t0
        time.sleep(0.02)
    results = []
    for i, p in enumerate(procs):
        out, err = p.communicate(timeout=60)
        results.append((p.returncode, out, err, ended.get(i, 1e9)))
    codes = sorted(r[0] for r in results)
    assert codes == [0, 2], results
    winner = next(r for r in results if r[0] == 0)
    loser = next(r for r in results if r[0] == 2)
    lines = loser[2].strip().splitlines()
    assert len(lines) == 1 and 'exists already' in lines[0] and 'Traceback' not in loser[2]
    assert loser[1] == ''                       # nothing ran: no summary
    assert loser[3] < winner[3]                 # it stopped before the winner's run ended
    bag = tmp_path / 'same'
    assert sorted(p.name for p in bag.iterdir()) == ['metadata.yaml', 'params.yaml',
                                                     'same.mcap']
    from eha_analysis.scoring import score_bag
    score, _ = score_bag(bag)
    assert not score['warnings']



def _kill_during_run(p, victim_name):
    """SIGKILL the child ``victim_name`` of the run ``p`` once its plant has started (the
    barrier takes about 1 s); -> (stdout, stderr, seconds from the kill to the run's end)."""
    victim = _wait_child(p.pid, victim_name)
    _wait_child(p.pid, 'plant_node')
    time.sleep(3.0)
    os.kill(victim, signal.SIGKILL)
    t_kill = time.monotonic()
    out, err = p.communicate(timeout=120)
    return out, err, time.monotonic() - t_kill


def _reap(p):
    if p.poll() is None:
        p.kill()
        p.communicate()


def _run_with_a_killed_node(victim_name, *args):
    """``eha run *args`` whose child ``victim_name`` is SIGKILLed (_kill_during_run); the run
    fails with exit code 1 and no traceback -> (stdout, stderr, seconds from the kill to the
    run's end)."""
    p = _popen('run', *args)
    try:
        out, err, after = _kill_during_run(p, victim_name)
    finally:
        _reap(p)
    assert p.returncode == 1, err
    assert 'Traceback' not in err
    return out, err, after

@pytest.mark.parametrize('layout', ['composed', 'processes'])
def test_disk_full_ends_the_run_with_one_line(tmp_path, layout):
    (tmp_path / 'small').mkdir()
    with tmpfs(tmp_path / 'small', 'size=300k') as bags:
        t0 = time.monotonic()
        r = eha('run', '--bags-dir', bags, '--bag', 'b', '--duration', '20', '--quiet',
                '--layout', layout, timeout=120)
        wall = time.monotonic() - t0
        assert r.returncode not in (0, 2), (r.returncode, r.stderr)
        assert 'Traceback' not in r.stderr + r.stdout
        errors = [ln for ln in r.stderr.splitlines() if ln.startswith('eha run: error:')]
        assert len(errors) == 1, r.stderr
        assert 'recording failed: disk full' in errors[0], errors[0]
        assert _sim_time(r.stdout) < 20.0 and wall < 60.0
        params = bags / 'b' / 'params.yaml'
        assert not params.exists() or params.stat().st_size > 0
        assert not list((bags / 'b').glob('.*.tmp'))


def test_realtime_node_death_is_reported_at_once_and_the_run_goes_on(tmp_path):
    duration = 5.0
    out, err, _ = _run_with_a_killed_node(
        'force_loop_node', '--bags-dir', tmp_path, '--bag', 'rt', '--duration', duration,
        '--mode', 'realtime', '--layout', 'processes', '--quiet', '--controller', 'dbc')
    notice = [ln for ln in err.splitlines() if ln.startswith('eha: force_loop exited with -9')]
    assert len(notice) == 1, err
    assert abs(_sim_time(out) - duration) < 0.05, out    # the run went on to its end
    assert any(ln.startswith('eha run: error: force_loop exited with -9') for ln in
               err.splitlines()), err
    # the plant's watchdog warnings are echoed, at most about one per second
    plant_lines = [ln for ln in err.splitlines() if '[plant]' in ln]
    assert plant_lines, err
    assert len(plant_lines) <= 2 * (duration + 2), err
    assert all(('[WARN]' in ln or '[ERROR]' in ln or 'suppressed' in ln) for ln in plant_lines)


def test_lockstep_node_death_stops_the_run_at_once(tmp_path):
    out, err, after = _run_with_a_killed_node(
        '/matched_observer_node', '--bags-dir', tmp_path, '--bag', 'ls', '--duration', '200',
        '--layout', 'processes', '--quiet', '--controller', 'dbc')
    assert any(ln.startswith('eha run: error: matched_observer exited with -9') for ln in
               err.splitlines()), err
    assert _sim_time(out) < 200.0 and after < 30.0


def test_bag_writer_takes_an_empty_claimed_directory_only(tmp_path):
    from eha_analysis.bag import BagError
    from eha_analysis.bag_writer import BagWriter

    from eha_common import topics as T
    topics = {T.STATE: T.TOPIC_TYPES[T.STATE]}
    claimed = tmp_path / 'claimed'
    claimed.mkdir()
    w = BagWriter(claimed, topics)
    w.write(w.connections[T.STATE], 1, T.encode_state(0.0, 0, 0, 0))
    w.close()
    assert sorted(p.name for p in claimed.iterdir()) == ['claimed.mcap', 'metadata.yaml']
    before = {p.name: p.read_bytes() for p in claimed.iterdir()}
    with pytest.raises(BagError, match='not empty'):
        BagWriter(claimed, topics)
    assert {p.name: p.read_bytes() for p in claimed.iterdir()} == before
    f = tmp_path / 'afile'
    f.write_text('x')
    with pytest.raises(BagError, match='exists already'):
        BagWriter(f, topics)
    assert f.read_text() == 'x'


@pytest.mark.parametrize('mode', ['realtime', 'lockstep'])
def test_a_start_barrier_that_times_out_stops_the_run_naming_what_is_missing(make_system,
                                                                          mode):
    """Real time as lockstep: a chain that starts without a reader it expects (here a
    recorder that never comes) would record nothing on those topics, so the plant stops."""
    sysm = make_system('proposed', 'vfs', 'case1', mode=mode, duration=30.0,
                       plant_overrides={'startup.extra_subscribers': 1,
                                        'startup.timeout': 2.0})
    plant = sysm.procs['plant']
    assert plant.wait(120) == 1, plant.tail()
    log = Path(plant.log_path).read_text()
    assert 'start-up timeout: still missing' in log and 'recorder of /eha/state' in log, log
    assert 'all nodes present: starting' not in log
