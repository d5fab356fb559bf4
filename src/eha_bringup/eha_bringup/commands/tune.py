"""Tune one controller's gains and write a gain file (``eha sim/run --gains FILE``).

eha tune --controller C [--profile ideal|bench] [--out FILE] [--workers 2] [--rounds 3]
         [--search descent|optuna] [--trials N] [--study FILE] [--sampler cmaes|tpe] [--seed S]
         [--draws N] [--worst W] [--fault-cases K ...] [--start NAME|FILE]
         [--scheduler pool|local|tcp://H:P] [--quiet]

--search optuna (implied by --trials, --study or --sampler): eha_bringup.optuna_search, the
same cost, bounds, start and training worlds as the descent below (docs/scale.md).

The one procedure for every controller (docs/paper-mapping.md section 9):
- training runs (not evaluation runs): several worlds (``train_worlds``), the ideal profile
  (no mismatch, no noise) and the realistic profile with *random* mismatch draws and noise
  seeds ``TRAIN_SEEDS`` (the evaluations use the set mismatch and seed 0; ``eha sweep``
  uses ``run_seed(S, i)``, which never gives a training seed), case1, vfs and ramp (never
  a held-out trajectory, registry.HELD_OUT_TRAJECTORIES), the first ``TRAIN_DURATION`` s
  (``--fault-cases K``: also vfs and ramp under fault case K in the same worlds, to
  ``TRAIN_POST_FAULT`` s after its onset);
  with ``--profile bench`` the worlds are the bench random draws ``BENCH_TRAIN_SEEDS`` (the
  bench magnitudes within their tolerance ranges and the mismatch drawn per seed), the same
  runs, cost, bounds and search, started from the shipped ``tuned`` set;
- cost: the mean over the training runs of eRMS (mm, true position), plus ``--worst W``
  times the worst run's eRMS (the robustness term, default 0), infinite if any run
  diverges or breaks a bound on control effort and noise amplification, the same for every
  controller: RMS(u) <= ``U_RMS_MAX`` V, RMS(u_k - u_k-1) <= ``DU_RMS_MAX`` V, clamped
  steps <= 1 %; the bounds hold in every world, so a gain set that chatters (saturated
  bang-bang u) in one world is refused even if another world hides it;
- search: coordinate descent in log2 of the controller's tunable gains (``TUNABLE``, within
  ``bounds``),
  steps of x4, then x2, then x1.41; a step is kept if it lowers the cost; at most
  ``--rounds`` passes per step size. Starts from the Section 4.1 gains, which break a bound
  in some draws: candidates are ordered by (failing runs, mean eRMS over every run), so the
  search leaves the infeasible region first.
"""

import argparse
import math
import time
from collections.abc import Callable, Iterable, Sequence
from typing import Any

import numpy as np
from eha_controller.gains import ControllerGains

from eha_bringup import batch, gainsets, jit_engine, system
from eha_bringup.batch import map_runs
from eha_bringup.commands import UsageError
from eha_bringup.optuna_search import SAMPLERS, search
from eha_bringup.scenarios import get_scenario
from eha_common import registry

#: one training run's row: (run, eRMS [mm], None or the bound it breaks)
Row = tuple[str, float, str | None]
#: the search's key of a candidate: (failing runs, cost [mm])
Key = tuple[float, float]

#: the seeds training draws come from (``--draws N``: the first N; at most MAX_DRAWS): never
#: an evaluation seed (0, eha sweep's run_seed and eha report skip every one of them)
MAX_DRAWS = 100
TRAIN_SEED_POOL = tuple(range(1001, 1001 + MAX_DRAWS))
BENCH_TRAIN_SEED_POOL = tuple(range(2001, 2001 + MAX_DRAWS))
RESERVED_SEEDS = frozenset(TRAIN_SEED_POOL) | frozenset(BENCH_TRAIN_SEED_POOL)
#: realistic random draws (mismatch and noise) of the default procedure (``--draws 3``)
TRAIN_SEEDS = TRAIN_SEED_POOL[:3]
TRAIN_DURATION = 6.0
#: the training runs: never a held-out trajectory (registry.HELD_OUT_TRAJECTORIES)
TRAIN_RUNS = (('vfs', 'case1'), ('ramp', 'case1'))
if any(registry.held_out(traj) for traj, _ in TRAIN_RUNS):
    raise RuntimeError('tune.TRAIN_RUNS holds a held-out trajectory')
#: a training run under a fault case (--fault-cases) lasts to this long after the onset [s]
TRAIN_POST_FAULT = 4.0
U_RMS_MAX = 3.0
DU_RMS_MAX = 0.05
#: the search of ``eha tune`` without --search (docs/scale.md: the comparison)
SEARCH = 'descent'
TUNABLE = {
    'proposed': ('k1', 'gamma1', 'eta', 'k3', 'kappa1', 'kappa2'),
    'bsmcdo': ('k1', 'gamma1', 'eta', 'k3', 'kappa1', 'kappa2'),
    'dbc': ('k1', 'gamma1', 'k3'),
    'pidff': ('pid_kp', 'pid_ki', 'pid_kd', 'kf', 'kf_i'),
    'adrc': ('adrc_wo', 'adrc_wc', 'kf', 'kf_i', 'kf_flow'),
}
STEPS = (2.0, 1.0, 0.5)        # log2 step sizes
BOUNDS = (1e-2, 1e5)
#: gains in other units than the rest: their own bounds (PID gains in force units: kp = 3 m
#: w^2 [N/m], ki = m w^3 [N/(m s)] for w up to 1e3 rad/s; adrc_wo Ts < 1 at Ts = 1 ms)
GAIN_BOUNDS = {'pid_kp': (1e-2, 1e8), 'pid_ki': (1e-2, 1e11), 'pid_kd': (1e-2, 1e6),
               'adrc_wo': (1e-2, 999.0)}


def tunable(controller: str) -> tuple[str, ...] | None:
    """The gains ``eha tune`` searches: TUNABLE's, else the registry entry's (a plug-in's
    ``ControllerEntry.tunable``); None without either."""
    return TUNABLE.get(controller) or tuple(registry.controller(controller).tunable) or None


def bounds(name: str) -> tuple[float, float]:
    """(lowest, highest) value the search tries for gain ``name``."""
    return GAIN_BOUNDS.get(name, BOUNDS)


#: bench random draws (every bench magnitude and the mismatch drawn): the training worlds of
#: ``--profile bench``; not 0 (the evaluations) nor run_seed(0, i)
BENCH_TRAIN_SEEDS = BENCH_TRAIN_SEED_POOL[:4]


def train_seeds(profile: str = 'ideal', draws: int | None = None) -> tuple[int, ...]:
    """The random draws' seeds of ``profile``'s training worlds: TRAIN_SEEDS /
    BENCH_TRAIN_SEEDS, or the first ``draws`` of their pool (``--draws``)."""
    if profile == 'bench':
        return BENCH_TRAIN_SEEDS if draws is None else BENCH_TRAIN_SEED_POOL[:int(draws)]
    return TRAIN_SEEDS if draws is None else TRAIN_SEED_POOL[:int(draws)]


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument('--controller', required=True, choices=registry.controller_names())
    p.add_argument('--profile', default='ideal', choices=('ideal', 'bench'),
                   help='ideal (default): the ideal profile and realistic random draws; '
                        'bench: bench random draws BENCH_TRAIN_SEEDS')
    p.add_argument('--out', default=None, help='gain file to write (default gains_tuned_C.yaml)')
    batch.add_arguments(p)
    p.add_argument('--rounds', type=int, default=3, help='passes per step size (descent)')
    p.add_argument('--search', default=None, choices=('descent', 'optuna'),
                   help=f'coordinate descent or an Optuna study (default: optuna when '
                        f'--trials, --study or --sampler is given, else {SEARCH}; '
                        'docs/scale.md compares them)')
    p.add_argument('--trials', type=int, default=None,
                   help='optuna: trials in the study in all (default 40); a resumed study '
                        'runs the rest')
    p.add_argument('--study', default=None, metavar='FILE',
                   help='optuna: the study\'s file (.db/.sqlite: SQLite, else a journal); '
                        'a second call resumes it')
    p.add_argument('--sampler', default=None, choices=SAMPLERS,
                   help='optuna: the sampler (default: a resumed study\'s, else cmaes)')
    p.add_argument('--seed', type=int, default=0, help='optuna: the sampler\'s seed')
    p.add_argument('--draws', type=int, default=None,
                   help=f'random training draws (default {len(TRAIN_SEEDS)}, bench '
                        f'{len(BENCH_TRAIN_SEEDS)}; at most {MAX_DRAWS}): more draws, a gain '
                        'set robust over a wider spread of worlds')
    p.add_argument('--worst', type=float, default=0.0, metavar='W',
                   help='robustness term: cost = mean eRMS + W x worst run eRMS (default 0)')
    p.add_argument('--start', default=None, metavar='NAME|FILE',
                   help='start the search from this gain set (default: the Section 4.1 '
                        'gains; bench: the shipped tuned set)')
    p.add_argument('--fault-cases', nargs='+', default=(), metavar='K',
                   choices=[k for k in registry.CASE_NAMES if k != 'case1'],
                   help='also train on vfs and ramp under these fault cases (same training '
                        f'worlds, to {TRAIN_POST_FAULT:g} s after the onset)')


def train_worlds(profile: str = 'ideal',
                 draws: int | None = None) -> list[tuple[str, tuple[Any, ...]]]:
    """[(name, sections)]: the ideal profile and the realistic random draws TRAIN_SEEDS, or
    (``bench``) the bench random draws BENCH_TRAIN_SEEDS (each draws every bench magnitude
    within its tolerance range and the model mismatch; the evaluations use the set values
    and seed 0); ``draws``: that many draws of the pool instead (train_seeds)."""
    if profile == 'bench':
        return [(f'bench draw {s}', (system.profile_sections('bench', s,
                                                             random_mismatch=True),))
                for s in train_seeds('bench', draws)]
    return [('ideal', ())] + [
        (f'draw {s}', (system.profile_sections('realistic', s, random_mismatch=True),))
        for s in train_seeds(profile, draws)]


def train_runs(fault_cases: Iterable[str] = ()) -> list[tuple[str, str]]:
    """[(trajectory, case)]: TRAIN_RUNS and, per fault case, its trajectories under it."""
    return [*TRAIN_RUNS, *((traj, k) for k in fault_cases for traj, _ in TRAIN_RUNS)]


def evaluate(controller: str, gains: ControllerGains, duration: float | None = None,
             profile: str = 'ideal', draws: int | None = None,
             fault_cases: Iterable[str] = ()) -> list[Row]:
    """[(run, eRMS mm, None or the bound it breaks)] for every world x train_runs()."""
    duration = TRAIN_DURATION if duration is None else duration
    rows: list[Row] = []
    for world, sections in train_worlds(profile, draws):
        for traj, case in train_runs(fault_cases):
            where = f'{world} {traj}' + ('' if case == 'case1' else f' {case}')
            sc = get_scenario(traj, case)
            d = duration if sc.t_fault is None else max(duration,
                                                        sc.t_fault + TRAIN_POST_FAULT)
            try:
                with np.errstate(all='ignore'):
                    r = jit_engine.run(controller, sc, gains, d, sections=sections)
                e = float(r.metrics()['full']['erms'])
            except (ValueError, FloatingPointError, ZeroDivisionError):
                e = math.inf
            if not math.isfinite(e):
                rows.append((where, math.inf, 'diverged'))
                continue
            u = r.data['u']
            u_rms = float(np.sqrt(np.mean(u ** 2)))
            du_rms = float(np.sqrt(np.mean(np.diff(u) ** 2)))
            clamped = float(np.mean(np.abs(u) >= gains.u_max - 1e-12))
            bad = u_rms > U_RMS_MAX or du_rms > DU_RMS_MAX or clamped > 0.01
            rows.append((where, e, f'bound (u_rms {u_rms:.3g}, du_rms {du_rms:.3g}, '
                         f'clamped {clamped:.3g})' if bad else None))
    return rows


def combine(errs: Sequence[float], worst: float = 0.0) -> float:
    """The cost of the training runs' eRMS: their mean plus ``worst`` x the largest."""
    return float(np.mean(errs) + worst * np.max(errs)) if worst else float(np.mean(errs))


def _summary(rows: Sequence[Row], worst: float = 0.0) -> tuple[float, str]:
    """(cost, details): combine() of the eRMS, infinite if any run diverges or breaks a
    bound."""
    bad = [f'{why} ({where})' for where, _, why in rows if why]
    if bad:
        return math.inf, '; '.join(bad)
    errs = [e for _, e, _ in rows]
    return combine(errs, worst), f'ok (worst run {max(errs):.4g} mm)'


def cost(controller: str, gains: ControllerGains, duration: float | None = None,
         profile: str = 'ideal', draws: int | None = None, worst: float = 0.0,
         fault_cases: Iterable[str] = ()) -> tuple[float, str]:
    """(cost, details) of gains on the training runs."""
    return _summary(evaluate(controller, gains, duration, profile, draws, fault_cases), worst)


def _eval(job: tuple[Any, ...]) -> Key:
    """The search's key: (runs that diverge or break a bound, mean eRMS over every run), so
    that from an infeasible start (the Section 4.1 gains saturate in some draws) the search
    first lowers the number of failing runs; a feasible key is (0, cost)."""
    controller, changes, *rest = job
    defaults: tuple[Any, ...] = ('ideal', None, 0.0, ())
    values: list[Any] = [*rest, *defaults[len(rest):]]
    profile, draws, worst, fault_cases = values
    try:
        g = ControllerGains().replace(**changes)
    except ValueError:
        return (math.inf, math.inf)
    rows = evaluate(controller, g, profile=profile, draws=draws, fault_cases=fault_cases)
    return (sum(why is not None for _, _, why in rows), combine([e for _, e, _ in rows], worst))


def start_gains(controller: str, profile: str = 'ideal',
                start: str | None = None) -> dict[str, float]:
    """{gain: value} every search starts from: ``start`` (a gain set's name or file), else the
    Section 4.1 gains, or (bench) the shipped ideal-trained set."""
    names = tunable(controller)
    if names is None:
        raise UsageError(f'no tunable gains listed for {controller!r}')
    d = ControllerGains()
    if profile == 'bench':
        # the bench search starts from the shipped ideal-trained set (``tuned``): from the
        # Section 4.1 gains the proposed controller stays infeasible in the bench draws
        d = gainsets.load('tuned', controller)
    if start is not None:
        d = gainsets.load(start, controller)
    return {n: float(getattr(d, n)) for n in names}


def tune(controller: str, workers: int = 2, rounds: int = 3,
         log: Callable[[str], None] = print, profile: str = 'ideal', draws: int | None = None,
         worst: float = 0.0, fault_cases: Iterable[str] = (),
         start: str | None = None) -> tuple[dict[str, float], float, int, float]:
    """Coordinate descent from start_gains (module docstring) -> (gains, cost [mm], number
    of evaluations, wall time [s])."""
    cur = start_gains(controller, profile, start)
    names = tunable(controller) or ()   # start_gains refused a controller without a list

    def mapper(f: Callable[[Any], Key], xs: Sequence[Any]) -> list[Key]:
        return map_runs(f, xs, workers, desc='candidates')
    t0 = time.monotonic()
    best = _eval((controller, cur, profile, draws, worst, tuple(fault_cases)))
    evals = 1
    log(f'start: {best[0]} failing runs, cost {best[1]:.5g} mm {cur}')
    for step in STEPS:
        for _ in range(rounds):
            improved = False
            for n in names:
                cands: list[dict[str, float]] = []
                for sgn in (1.0, -1.0):
                    v = cur[n] * 2.0 ** (sgn * step)
                    lo, hi = bounds(n)
                    if lo <= v <= hi:
                        cands.append({**cur, n: v})
                costs = mapper(_eval, [(controller, c, profile, draws, worst,
                                        tuple(fault_cases)) for c in cands])
                evals += len(cands)
                for c, j in zip(cands, costs, strict=True):
                    if j < best:
                        best, cur, improved = j, c, True
                log(f'  step x{2 ** step:.3g} {n}: {best[0]} failing runs, '
                    f'cost {best[1]:.5g} mm')
            if not improved:
                break
    wall = time.monotonic() - t0
    final = best[1] if best[0] == 0 else math.inf
    log(f'{controller}: cost {final:.5g} mm after {evals} evaluations in {wall:.0f} s: {cur}')
    return cur, final, evals, wall


def run(args: argparse.Namespace) -> int:
    if args.workers < 1 or args.rounds < 1:
        raise UsageError('--workers and --rounds must be >= 1')
    if args.draws is not None and not 1 <= args.draws <= MAX_DRAWS:
        raise UsageError(f'--draws must be in 1..{MAX_DRAWS}, got {args.draws}')
    if not (math.isfinite(args.worst) and args.worst >= 0.0):
        raise UsageError(f'--worst must be a finite number >= 0, got {args.worst}')
    optuna_only = [o for o in ('trials', 'study', 'sampler') if getattr(args, o) is not None]
    if args.search == 'descent' and optuna_only:
        raise UsageError(f'--{optuna_only[0]} is an option of --search optuna')
    if args.search is None:
        args.search = 'optuna' if optuna_only else SEARCH
    if args.search == 'optuna':
        cur, best, evals, wall, _ = search(
            args.controller, start_gains(args.controller, args.profile, args.start),
            40 if args.trials is None else args.trials, args.sampler,
            args.study, args.workers, args.seed, args.profile,
            extra=(args.draws, args.worst, tuple(args.fault_cases)), bounds=bounds,
            evaluate=_eval)
    else:
        cur, best, evals, wall = tune(args.controller, args.workers, args.rounds,
                                      profile=args.profile, draws=args.draws,
                                      worst=args.worst, fault_cases=tuple(args.fault_cases),
                                      start=args.start)
    suffix = '_bench' if args.profile == 'bench' else ''
    out = args.out or f'gains_tuned{suffix}_{args.controller}.yaml'
    rounded = {k: float(f'{v:.4g}') for k, v in cur.items()}
    how = (f' --search optuna --trials {args.trials} --seed {args.seed}'
           if args.search == 'optuna' else '') + \
        (f' --draws {args.draws}' if args.draws is not None else '') + \
        (f' --worst {args.worst:g}' if args.worst else '') + \
        (f' --fault-cases {" ".join(args.fault_cases)}' if args.fault_cases else '') + \
        (f' --start {args.start}' if args.start else '')
    gainsets.write(out, f'tuned{suffix}', f'eha tune --controller {args.controller} '
                   f'--profile {args.profile}{how}: training cost {best:.4g} mm, {evals} '
                   f'evaluations, {wall:.0f} s', {args.controller: rounded})
    print(f'wrote {out}')
    return 0
