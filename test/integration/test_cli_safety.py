"""Bad input to ``eha run`` / ``eha compare``: one line on stderr, exit 2, nothing started,
nothing left behind (issue #11); --set float literals; compare's note on faults scheduled
after the end of the runs; a bag that cannot be scored after ``eha run``."""

import os
import subprocess
import sys
import tempfile
import uuid
from pathlib import Path

import pytest
from system_runs import tmpfs


def eha(*args, timeout=180, cwd=None):
    return subprocess.run([sys.executable, '-m', 'eha_bringup.cli', *map(str, args)],
                          capture_output=True, text=True, timeout=timeout, cwd=cwd,
                          env=os.environ.copy())


def _tree(path):
    return sorted(str(p.relative_to(path)) for p in Path(path).rglob('*'))


def _log_dirs(name):
    return list(Path(tempfile.gettempdir()).glob(f'eha-{name}-*'))


def _assert_refused(r, name, *words):
    assert r.returncode == 2, (r.returncode, r.stderr)
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and 'Traceback' not in r.stderr, r.stderr
    assert lines[0].startswith('eha run: error: ') or lines[0].startswith('eha compare: error'), \
        lines[0]
    for w in words:
        assert w in lines[0], lines[0]
    assert _log_dirs(name) == [], 'a run was started (log directory created)'


@pytest.mark.parametrize('where, words', [
    ('under_file', ('is a file',)),
    ('is_file', ('not a directory',)),
])
def test_bags_dir_that_cannot_be_one(tmp_path, where, words):
    f = tmp_path / 'afile'
    f.write_text('x')
    bags = f / 'bags' if where == 'under_file' else f
    name = f'b{uuid.uuid4().hex[:8]}'
    before = _tree(tmp_path)
    r = eha('run', '--bags-dir', bags, '--bag', name, '--duration', '1', '--quiet')
    _assert_refused(r, name, '--bags-dir', *words)
    assert _tree(tmp_path) == before


def test_bags_dir_on_a_read_only_file_system(tmp_path):
    ro = tmp_path / 'ro'
    ro.mkdir()
    with tmpfs(ro, 'ro,size=64k'):
        name = f'b{uuid.uuid4().hex[:8]}'
        for bags in (ro, ro / 'sub'):
            r = eha('run', '--bags-dir', bags, '--bag', name, '--duration', '1', '--quiet')
            _assert_refused(r, name, '--bags-dir', 'read-only')
        assert list(ro.iterdir()) == []


@pytest.mark.parametrize('bag', ['../escaped', 'a/b', '..', 'x/../y', '/tmp/abs'])
def test_bag_names_that_leave_the_bags_dir(tmp_path, bag):
    bags = tmp_path / 'bags'
    r = eha('run', '--bags-dir', bags, '--bag', bag, '--duration', '1', '--quiet')
    _assert_refused(r, 'escaped', '--bag', 'leave the bags directory')
    assert _tree(tmp_path) == []


@pytest.mark.parametrize('args, words', [
    (('--duration', '1e300'), ('duration must be <=',)),
    (('--duration', '0'), ('positive',)),
    (('--set', 'gains.kk1=3'), ("'gains.kk1'",)),
    (('--set', 'gains.k1=abc'), ('must be a number',)),
])
def test_run_values_refused_before_starting(tmp_path, args, words):
    name = f'b{uuid.uuid4().hex[:8]}'
    r = eha('run', '--bags-dir', tmp_path / 'bags', '--bag', name, '--quiet', *args)
    _assert_refused(r, name, *words)
    assert _tree(tmp_path) == []


def test_compare_duration_refused_before_starting(tmp_path):
    r = eha('compare', '--out', tmp_path / 'rep', '--duration', '1e300')
    assert r.returncode == 2 and len(r.stderr.strip().splitlines()) == 1, r.stderr
    assert 'duration must be <=' in r.stderr and not (tmp_path / 'rep').exists()


@pytest.mark.parametrize('text', ['4e1', '1e-3', '40.0e0'])
def test_set_float_literals_reach_the_nodes(tmp_path, text):
    import yaml
    r = eha('run', '--bags-dir', tmp_path, '--bag', 'b', '--duration', '0.2', '--quiet',
            '--controller', 'dbc', '--set', f'gains.k1={text}')
    assert r.returncode == 0, r.stderr
    params = yaml.safe_load((tmp_path / 'b' / 'params.yaml').read_text())
    # the flat --set row, and the same value in its owner's section of the default gain set
    # (eha run without --gains: the set tuned for the profile), which it wins over
    assert params['overrides']['gains.k1'] == float(text)
    assert params['overrides']['position_loop']['gains.k1'] == float(text)
    over = params['parameter_files']['overrides.yaml']
    for node in ('/**', 'position_loop'):
        value = over[node]['ros__parameters']['gains']['k1']
        assert value == float(text) and isinstance(value, float), node


def test_compare_warns_when_the_fault_comes_after_the_end(tmp_path):
    out = tmp_path / 'rep'
    r = eha('compare', '--out', out, '--duration', '0.3', '--controllers', 'dbc',
            '--trajectories', 'ramp', '--cases', 'case1', 'case2', 'case2-severe',
            timeout=300)
    assert r.returncode == 0, r.stderr
    warnings = [ln for ln in r.stderr.splitlines() if 'scheduled at' in ln]
    assert len(warnings) == 2, r.stderr
    assert any('case2:' in w for w in warnings) and any('case2-severe:' in w for w in warnings)
    assert all(w.startswith('eha compare: warning: ') for w in warnings)
    report = (out / 'report.md').read_text()
    assert report.count('scheduled at 10 s') == 2


def test_run_with_an_unscorable_bag_exits_2_with_one_line(tmp_path, monkeypatch, capsys,
                                                          write_malformed_bag):
    """``eha run`` scores the bag it recorded; a bag with a malformed message is one line
    and exit 2, like ``eha score`` (the run itself is replaced by one that writes it)."""
    from eha_bringup.commands import run as run_command

    from eha_bringup import bringup, cli
    path = tmp_path / 'bad'

    def fake_run(*args, **kwargs):
        write_malformed_bag(path)
        return bringup.RunOutcome(0, path, 0.1, 0.005, {'plant': 0}, tmp_path)
    monkeypatch.setattr(run_command, 'run_scenario', fake_run)   # where eha run calls it
    rc = cli.main(['run', '--bags-dir', str(tmp_path), '--bag', 'bad', '--quiet'])
    err = capsys.readouterr().err
    assert rc == 2 and len(err.strip().splitlines()) == 1, err
    assert 'malformed' in err and str(path) in err and 'Traceback' not in err
