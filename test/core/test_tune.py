"""eha tune: the cost's bounds, and a (short) tuning writes a gain file sim takes."""

import argparse
import math

import pytest
from eha_bringup.commands import tune
from eha_controller.gains import ControllerGains

from eha_bringup import gainsets


def test_cost_refuses_a_bound_violation(monkeypatch):
    monkeypatch.setattr(tune, 'TRAIN_DURATION', 0.3)
    j, why = tune.cost('dbc', ControllerGains(), duration=0.3)
    assert math.isfinite(j) and why.startswith('ok')
    monkeypatch.setattr(tune, 'DU_RMS_MAX', 0.0)
    j, why = tune.cost('dbc', ControllerGains(), duration=0.3)
    assert j == math.inf and why.startswith('bound')


def test_short_tuning_lowers_the_cost_and_writes_a_gain_file(monkeypatch, tmp_path):
    monkeypatch.setattr(tune, 'TRAIN_DURATION', 0.5)
    monkeypatch.setattr(tune, 'STEPS', (2.0,))
    cur, best, evals, _ = tune.tune('dbc', workers=1, rounds=1, log=lambda *_: None)
    start = tune.cost('dbc', ControllerGains(), duration=0.5)[0]
    assert best <= start and evals >= 2
    p = gainsets.write(tmp_path / 'g.yaml', 'tuned', 'test', {'dbc': cur})
    g = gainsets.load(p, 'dbc')
    assert all(getattr(g, k) == v for k, v in cur.items())


def test_robustness_options_draws_worst_and_fault_cases():
    # --draws N: the first N seeds of the pool, none an evaluation seed (sweep.run_seed)
    assert tune.train_seeds('ideal') == tune.TRAIN_SEEDS == (1001, 1002, 1003)
    assert tune.train_seeds('bench') == tune.BENCH_TRAIN_SEEDS == (2001, 2002, 2003, 2004)
    assert tune.train_seeds('ideal', 12) == tuple(range(1001, 1013))
    assert len(tune.train_worlds('ideal', 12)) == 13   # the ideal world and 12 draws
    # --worst W: mean + W x the worst run
    assert tune.combine([1.0, 2.0, 6.0]) == 3.0
    assert tune.combine([1.0, 2.0, 6.0], worst=0.5) == 6.0
    # --fault-cases K: the training trajectories again under K, never a held-out one
    runs = tune.train_runs(('case2-severe',))
    assert runs == [('vfs', 'case1'), ('ramp', 'case1'), ('vfs', 'case2-severe'),
                    ('ramp', 'case2-severe')]


def test_robustness_options_refuse_bad_values():
    from eha_bringup.commands import UsageError
    p = argparse.ArgumentParser()
    tune.add_arguments(p)
    for bad in (['--draws', '0'], ['--draws', str(tune.MAX_DRAWS + 1)], ['--worst', '-1'],
                ['--worst', 'nan']):
        with pytest.raises(UsageError):
            tune.run(p.parse_args(['--controller', 'dbc', *bad]))
    with pytest.raises(SystemExit):      # a fault case must be a registered fault case
        p.parse_args(['--controller', 'dbc', '--fault-cases', 'case1'])
