"""The Optuna search of ``eha tune --search optuna``: the same cost, bounds, start and
training worlds as the coordinate descent (commands/tune.py), another search.

- space: every tunable gain of the controller (tune.TUNABLE), log-uniform within
  tune.bounds(name) (the descent's bounds; it steps in log2 too);
- objective: tune._eval's key (runs that diverge or break a bound, mean eRMS mm over every
  run) as one number that keeps its order: the mean eRMS when no run fails, else
  ``INFEASIBLE`` x failing runs + min(mean eRMS, ``INFEASIBLE`` - 1) (a feasible cost is
  below ``INFEASIBLE`` mm: the piston's stroke is smaller);
- the first trial is the descent's start (enqueued; CMA-ES also starts its mean there);
- trials go in batches of ``parallel`` through batch.map_runs (the pool, a LocalCluster or a
  Dask cluster: ``--scheduler``), asked and told in a fixed order, so that with the sampler's
  seed the study is the same whatever the scheduler;
- ``storage``: a file, SQLite (``.db``, ``.sqlite``, ``.sqlite3``) or else an Optuna journal;
  a second call with the same file continues the study up to ``trials`` trials in all.
"""

import math
import time
import warnings
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

from eha_bringup.batch import map_runs
from eha_bringup.commands import UsageError

#: a feasible cost (mean eRMS, mm) is below this; a failing run adds this much
INFEASIBLE = 1e3
SAMPLERS = ('cmaes', 'tpe')

#: tune._eval's key of a trial: (failing runs, mean eRMS mm)
Key = tuple[float, float]


def objective_value(key: Key) -> float:
    """One number from tune._eval's (failing runs, mean eRMS), in the same order."""
    failing, mean = key
    if failing == 0 and math.isfinite(mean):
        return float(mean)
    failing = failing if math.isfinite(failing) else 1e3
    mean = mean if math.isfinite(mean) else INFEASIBLE - 1
    return INFEASIBLE * float(failing) + min(float(mean), INFEASIBLE - 1)


def storage_of(path: str | Path) -> Any:
    """The Optuna storage of a study file: SQLite by its suffix, else a journal file."""
    import optuna  # local: heavy (optuna, ~0.1 s), eha tune --search optuna only
    name = str(path)
    if name.endswith(('.db', '.sqlite', '.sqlite3')):
        return optuna.storages.RDBStorage(f'sqlite:///{name}')
    from optuna.storages.journal import JournalFileBackend  # local: as optuna
    return optuna.storages.JournalStorage(JournalFileBackend(name))


def _sampler(name: str, start: dict[str, float], seed: int) -> Any:
    import optuna  # local: heavy (optuna, ~0.1 s), eha tune --search optuna only
    if name == 'cmaes':
        with warnings.catch_warnings():
            # x0 (the mean's start) is deprecated from Optuna 4.9 (removed in 6.0) without a
            # replacement but a warm start from other trials: without it the mean would
            # start at the bounds' geometric middle, not where the descent starts
            warnings.simplefilter('ignore', FutureWarning)
            return optuna.samplers.CmaEsSampler(x0=start, seed=seed,
                                                warn_independent_sampling=False)
    if name == 'tpe':
        return optuna.samplers.TPESampler(seed=seed)
    raise ValueError(f'--sampler {name!r}: not one of {", ".join(SAMPLERS)}')


def search(controller: str, start: dict[str, float], trials: int, sampler: str | None = None,
           storage: str | Path | None = None, parallel: int = 2, seed: int = 0,
           profile: str = 'ideal', log: Callable[[str], object] = print,
           extra: Sequence[Any] = (), *, bounds: Callable[[str], tuple[float, float]],
           evaluate: Callable[[tuple[Any, ...]], Key]
           ) -> tuple[dict[str, float], float | None, int, float, int]:
    """(best gains {name: value}, best cost mm (inf: none feasible), trials run now, wall s,
    trials in the study). ``start``: the descent's start {name: value}; ``storage``: a study
    file or None (in memory); ``sampler`` None: the resumed study's, else cmaes; ``extra``:
    the descent's robustness options (draws, worst, fault cases), passed to ``evaluate``;
    ``bounds(name)`` -> (lo, hi) and ``evaluate`` are the descent's (commands/tune.py:
    bounds, _eval: a module-level function, the pool's workers import it)."""
    import optuna  # local: heavy (optuna, ~0.1 s), eha tune --search optuna only

    optuna.logging.set_verbosity(optuna.logging.WARNING)
    warnings.filterwarnings('ignore', category=optuna.exceptions.ExperimentalWarning)
    if trials < 1 or parallel < 1:
        raise UsageError('--trials and the parallel trials must be >= 1')
    names = tuple(start)
    dists: dict[str, optuna.distributions.BaseDistribution] = {
        n: optuna.distributions.FloatDistribution(*bounds(n), log=True) for n in names}
    for n, v in start.items():
        lo, hi = bounds(n)
        if not lo <= v <= hi:       # a start outside the bounds: the nearest bound
            start[n] = min(max(v, lo), hi)
    study_name = f'eha-tune-{controller}-{profile}'
    store: Any = storage_of(storage) if storage else None
    if sampler is None:     # a resumed study keeps its sampler
        try:
            sampler = optuna.load_study(study_name=study_name,
                                        storage=store).user_attrs.get('sampler')
        except (KeyError, ValueError):
            pass
        sampler = sampler or 'cmaes'
    study = optuna.create_study(
        storage=store, study_name=study_name,
        direction='minimize', load_if_exists=True,
        sampler=_sampler(sampler, start, seed))
    old = study.user_attrs.get('sampler')
    if old is not None and old != sampler:
        raise UsageError(f'--study {storage}: a {old} study, not {sampler} (use another file)')
    study.set_user_attr('sampler', sampler)
    done = [t for t in study.trials if t.state == optuna.trial.TrialState.COMPLETE]
    # trials a killed call left running are failed, so they do not count
    for t in study.trials:
        if t.state == optuna.trial.TrialState.RUNNING:
            study.tell(t.number, state=optuna.trial.TrialState.FAIL)
    if not study.trials:
        study.enqueue_trial(start)
    todo = max(0, trials - len(done))
    log(f'{study_name}: {len(done)} trials in the study, {todo} to run ({sampler}, '
        f'{parallel} at a time)')
    t0 = time.monotonic()
    ran = 0
    while ran < todo:
        batch = [study.ask(dists) for _ in range(min(parallel, todo - ran))]
        keys = map_runs(evaluate, [(controller, dict(t.params), profile, *extra) for t in batch],
                        parallel, desc='trials')
        for trial, key in zip(batch, keys, strict=True):
            trial.set_user_attr('failing_runs', float(key[0]))
            trial.set_user_attr('mean_erms_mm', float(key[1]))
            study.tell(trial, objective_value(key))
        ran += len(batch)
        best = study.best_trial
        log(f'  trial {best.number} best of {ran}/{todo}: '
            f'{best.user_attrs["failing_runs"]:g} failing runs, mean eRMS '
            f'{best.user_attrs["mean_erms_mm"]:.5g} mm')
    wall = time.monotonic() - t0
    best = study.best_trial
    gains = {n: float(best.params[n]) for n in names}
    cost = best.value if best.user_attrs['failing_runs'] == 0 else math.inf
    n_done = sum(t.state == optuna.trial.TrialState.COMPLETE for t in study.trials)
    log(f'{controller}: cost {cost:.5g} mm, best of {n_done} trials ({ran} now, '
        f'{wall:.0f} s): {gains}')
    return gains, cost, ran, wall, n_done
