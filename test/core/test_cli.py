import json
import os
import subprocess
import sys

import pytest


def _sim(*args):
    return subprocess.run([sys.executable, '-m', 'eha_bringup.cli', 'sim', *args],
                          capture_output=True, text=True, env=os.environ.copy(), timeout=120)


@pytest.mark.parametrize('args', [
    ('--duration', '-1'),
    ('--duration', 'nan'),
    ('--set', 'k3=inf'),
    ('--set', 'bogus=1'),
    ('--controller', 'pid'),
    ('--case', 'case9'),
])
def test_bad_input_exits_2_with_one_line(args):
    p = _sim(*args)
    assert p.returncode == 2
    assert 'Traceback' not in p.stderr
    assert len(p.stderr.strip().splitlines()) == 1


def test_json_output():
    p = _sim('--controller', 'dbc', '--trajectory', 'ramp', '--duration', '0.5', '--json')
    assert p.returncode == 0, p.stderr
    out = json.loads(p.stdout)
    assert out['metrics']['full']['erms'] > 0


# --- eha run / compare input checks (issue #11): pure functions, nothing is started -------

@pytest.mark.parametrize('text, value', [
    ('4e1', 40.0), ('1e-3', 1e-3), ('40.0e0', 40.0), ('40', 40.0), ('+2.5', 2.5),
    ('1_000', 1000.0), ('.5', 0.5),
])
def test_set_accepts_every_python_float_literal(text, value):
    from eha_bringup.commands.run import parse_overrides
    out = parse_overrides([f'gains.k1={text}'])
    assert out == {'gains.k1': value} and isinstance(out['gains.k1'], float)


def test_set_bools_ints_and_refusals():
    from eha_bringup.commands import UsageError
    from eha_bringup.commands.run import parse_overrides
    assert parse_overrides(['disturbance.enabled=false']) == {'disturbance.enabled': False}
    assert parse_overrides(['realtime.watchdog_periods=3e0']) == {'realtime.watchdog_periods': 3}
    for pair, words in [('gains.kk1=3', ("'gains.kk1'", 'unknown')),
                        ('gains.k1=abc', ('must be a number',)),
                        ('gains.k1=nan', ('finite',)),
                        ('realtime.watchdog_periods=2.5', ('integer',))]:
        with pytest.raises(UsageError) as err:
            parse_overrides([pair])
        assert all(w in str(err.value) for w in words), str(err.value)


def test_duration_checked_against_the_plant_row():
    from eha_bringup.commands import UsageError
    from eha_bringup.commands.run import check_duration

    from eha_common import blocks
    spec = next(s for s in blocks.PLANT.param_specs() if s.name == 'duration')
    check_duration(spec.max)
    for bad in (1e300, spec.max * 1.01, 0.0, -1.0, float('nan'), float('inf')):
        with pytest.raises(UsageError):
            check_duration(bad)


@pytest.mark.parametrize('name', ['../escaped', 'a/b', '..', '.', 'x..y', '', '/abs'])
def test_bag_names_that_leave_the_bags_dir_are_refused(name):
    from eha_bringup.bringup import bag_name_problem
    assert bag_name_problem(name)
    assert bag_name_problem('proposed_vfs_case1-run.2') is None


def test_bags_dir_problems(tmp_path):
    from eha_bringup.bringup import bags_dir_problem, claim_bag_dir, release_bag_dir
    f = tmp_path / 'afile'
    f.write_text('x')
    assert 'is a file' in bags_dir_problem(f / 'sub' / 'deeper')
    assert 'not a directory' in bags_dir_problem(f)
    assert bags_dir_problem(tmp_path / 'new' / 'bags') is None
    assert bags_dir_problem(tmp_path) is None
    assert list(tmp_path.iterdir()) == [f]          # checking creates nothing
    bag = tmp_path / 'new' / 'bags' / 'b'
    created = claim_bag_dir(bag)
    assert bag.is_dir() and len(created) == 2
    with pytest.raises(FileExistsError):
        claim_bag_dir(bag)
    assert release_bag_dir(bag, created) and list(tmp_path.iterdir()) == [f]


def test_log_echo_throttles_per_node():
    import io

    from eha_bringup.bringup import LogEcho
    now = {'t': 0.0}
    out = io.StringIO()
    echo = LogEcho(out, 1.0, clock=lambda: now['t'])

    def ros(level, node, text):
        return f'[{level}] [1.5] [{node}]: {text}\n'
    echo('system', ros('INFO', 'plant', 'progress'))          # not echoed
    for i in range(5):
        echo('system', ros('WARN', 'plant', f'late {i}'))
        now['t'] += 0.1
    echo('system', ros('ERROR', 'force_loop', 'boom'))        # another node: not throttled
    echo('recorder', 'recorder: error: bad path\n')          # plain error line: prefixed
    now['t'] = 1.05
    echo('system', ros('WARN', 'plant', 'late 5'))
    echo('system', ros('WARN', 'plant', 'late 6'))
    echo.flush()
    lines = out.getvalue().splitlines()
    assert lines == [ros('WARN', 'plant', 'late 0').strip(),
                     ros('ERROR', 'force_loop', 'boom').strip(),
                     '[recorder] recorder: error: bad path',
                     '[plant] (4 more warning/error lines suppressed)',
                     ros('WARN', 'plant', 'late 5').strip(),
                     '[plant] (1 more warning/error line suppressed; see the log)']


def test_compare_notes_faults_after_the_end():
    from eha_bringup.commands.compare import fault_after_end

    from eha_common import registry
    notes = fault_after_end(registry.CASE_NAMES, 3.0)
    faulted = [n for n, c in registry.CASES.items() if c.fault and c.t0 >= 3.0]
    assert len(notes) == len(faulted) and all(any(n in x for x in notes) for n in faulted)
    assert fault_after_end(registry.CASE_NAMES, 30.0) == []
    assert fault_after_end(registry.CASE_NAMES, None) == []


def test_compare_runs_side_by_side_in_lockstep_only():
    from argparse import Namespace

    from eha_bringup.commands import UsageError
    from eha_bringup.commands.compare import run_jobs
    cpus = os.cpu_count() or 1
    assert run_jobs(Namespace(jobs=None, mode='lockstep'), 18) == min(2 * cpus, 18)
    assert run_jobs(Namespace(jobs=None, mode='lockstep'), 1) == 1
    assert run_jobs(Namespace(jobs=None, mode='realtime'), 18) == 1
    assert run_jobs(Namespace(jobs=3, mode='realtime'), 18) == 3   # asked for: as asked
    assert run_jobs(Namespace(jobs=5, mode='lockstep'), 2) == 2
    with pytest.raises(UsageError):
        run_jobs(Namespace(jobs=0, mode='lockstep'), 18)
