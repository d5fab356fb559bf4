"""eha tune: the cost's bounds, and a (short) tuning writes a gain file sim takes."""

import math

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
