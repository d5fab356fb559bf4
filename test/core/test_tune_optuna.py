"""eha tune --search optuna: the descent's cost in one number, a study file a second call
resumes, the same study whatever runs the trials, a gain file eha sim takes."""

import math

import pytest
from eha_bringup.commands import UsageError, tune

from eha_bringup import batch, cli, gainsets, optuna_search


@pytest.fixture
def short(monkeypatch):
    monkeypatch.setattr(tune, 'TRAIN_DURATION', 0.3)


def test_objective_value_keeps_the_order_of_the_descents_key():
    keys = [(0, 0.1), (0, 2.0), (0, 900.0), (1, 0.05), (1, math.inf), (2, 0.01),
            (math.inf, math.inf)]
    values = [optuna_search.objective_value(k) for k in keys]
    assert values == sorted(values) and len(set(values)) == len(values)
    assert all(math.isfinite(v) for v in values)
    assert values[0] == 0.1


@pytest.mark.parametrize('suffix', ['db', 'journal'])
def test_a_second_call_resumes_the_study_and_sim_takes_the_gain_file(short, tmp_path,
                                                                     capsys, suffix):
    study = tmp_path / f'S.{suffix}'
    out = tmp_path / 'g.yaml'
    argv = ['tune', '--controller', 'dbc', '--study', str(study),     # --study: optuna
            '--out', str(out), '--workers', '1', '--quiet']
    assert cli.main([*argv, '--trials', '3']) == 0
    assert cli.main([*argv, '--trials', '5']) == 0
    text = capsys.readouterr().out
    assert '3 trials in the study, 2 to run' in text
    import optuna
    s = optuna.load_study(study_name='eha-tune-dbc-ideal',
                          storage=optuna_search.storage_of(study))
    assert len(s.trials) == 5
    assert all(t.state == optuna.trial.TrialState.COMPLETE for t in s.trials)
    # the first trial is the descent's start
    assert s.trials[0].params == tune.start_gains('dbc')
    g = gainsets.load(out, 'dbc')
    best = s.best_trial.params
    assert all(getattr(g, k) == pytest.approx(v, rel=1e-3) for k, v in best.items())
    assert cli.main(['sim', '--controller', 'dbc', '--trajectory', 'vfs', '--case', 'case1',
                     '--duration', '0.2', '--gains', str(out)]) == 0
    # another sampler on the same study file: refused, nothing added
    assert cli.main([*argv, '--trials', '7', '--sampler', 'tpe']) == 2
    assert 'cmaes study' in capsys.readouterr().err
    assert len(optuna.load_study(study_name='eha-tune-dbc-ideal',
                                 storage=optuna_search.storage_of(study)).trials) == 5


def test_the_study_is_the_same_on_the_pool_and_in_this_process(short):
    def trials(workers):
        with batch.session('pool', workers=workers, progress=False):
            gains, cost, ran, _, n = optuna_search.search(
                'dbc', tune.start_gains('dbc'), 4, 'tpe', None, parallel=2, seed=3,
                log=lambda *_: None, bounds=tune.bounds, evaluate=tune._eval)
        assert ran == n == 4
        return gains, cost
    assert trials(1) == trials(2)


def test_optuna_options_need_the_optuna_search():
    with pytest.raises(UsageError):
        tune.run(cli.build_parser('tune').parse_args(
            ['tune', '--controller', 'dbc', '--search', 'descent', '--trials', '3']))
