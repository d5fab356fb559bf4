"""Tune one controller's gains and write a gain file (``eha sim/run --gains FILE``).

eha tune --controller C [--out FILE] [--workers 2] [--rounds 3]

The one procedure for every controller (docs/paper-mapping.md section 9):
- training runs (not evaluation runs): the realistic profile with a *random* mismatch draw
  and noise seed ``TRAIN_SEED`` (the evaluations use the set mismatch and seed 0), case1,
  both trajectories, the first ``TRAIN_DURATION`` seconds;
- cost: the mean over the training runs of eRMS (mm, true position), infinite if a run
  diverges or breaks a bound on control effort and noise amplification, the same for every
  controller: RMS(u) <= ``U_RMS_MAX`` V, RMS(u_k - u_k-1) <= ``DU_RMS_MAX`` V, clamped
  steps <= 1 %;
- search: coordinate descent in log2 of the controller's tunable gains (``TUNABLE``),
  steps of x4, then x2, then x1.41; a step is kept if it lowers the cost; at most
  ``--rounds`` passes per step size. Starts from the Section 4.1 gains.
"""

import math
import time
from multiprocessing import Pool

import numpy as np

from eha_bringup.commands import UsageError
from eha_common import registry

TRAIN_SEED = 1001
TRAIN_DURATION = 6.0
TRAIN_RUNS = (('vfs', 'case1'), ('ramp', 'case1'))
U_RMS_MAX = 3.0
DU_RMS_MAX = 0.05
TUNABLE = {
    'proposed': ('k1', 'gamma1', 'eta', 'k3', 'kappa1', 'kappa2'),
    'bsmcdo': ('k1', 'gamma1', 'eta', 'k3', 'kappa1', 'kappa2'),
    'dbc': ('k1', 'gamma1', 'k3'),
}
STEPS = (2.0, 1.0, 0.5)        # log2 step sizes
BOUNDS = (1e-2, 1e5)


def add_arguments(p):
    p.add_argument('--controller', required=True, choices=registry.controller_names())
    p.add_argument('--out', default=None, help='gain file to write (default gains_tuned_C.yaml)')
    p.add_argument('--workers', type=int, default=2)
    p.add_argument('--rounds', type=int, default=3, help='passes per step size')


def cost(controller, gains, duration=None):
    """(cost, details) of gains on the training runs."""
    duration = TRAIN_DURATION if duration is None else duration
    from eha_bringup import system
    from eha_bringup.engine import run_in_process
    from eha_bringup.scenarios import get_scenario
    sections = (system.profile_sections('realistic', TRAIN_SEED, random_mismatch=True),)
    errs = []
    for traj, case in TRAIN_RUNS:
        try:
            with np.errstate(all='ignore'):
                r = run_in_process(controller, get_scenario(traj, case), gains, duration,
                                   sections=sections)
        except (ValueError, FloatingPointError, ZeroDivisionError):
            return math.inf, 'diverged'
        u = r.data['u']
        e = r.metrics()['full']['erms']
        if not math.isfinite(e):
            return math.inf, 'diverged'
        u_rms = float(np.sqrt(np.mean(u ** 2)))
        du_rms = float(np.sqrt(np.mean(np.diff(u) ** 2)))
        clamped = float(np.mean(np.abs(u) >= gains.u_max - 1e-12))
        if u_rms > U_RMS_MAX or du_rms > DU_RMS_MAX or clamped > 0.01:
            return math.inf, f'bound (u_rms {u_rms:.3g}, du_rms {du_rms:.3g}, clamped {clamped})'
        errs.append(e)
    return float(np.mean(errs)), 'ok'


def _eval(job):
    controller, changes = job
    from eha_controller.gains import ControllerGains
    try:
        g = ControllerGains().replace(**changes)
    except ValueError:
        return math.inf
    return cost(controller, g)[0]


def tune(controller, workers=2, rounds=3, log=print):
    from eha_controller.gains import ControllerGains
    names = TUNABLE.get(controller)
    if names is None:
        raise UsageError(f'no tunable gains listed for {controller!r}')
    d = ControllerGains()
    cur = {n: float(getattr(d, n)) for n in names}
    pool = Pool(workers) if workers > 1 else None
    mapper = pool.map if pool else (lambda f, xs: list(map(f, xs)))
    t0 = time.monotonic()
    best = _eval((controller, cur))
    evals = 1
    log(f'start cost {best:.5g} mm {cur}')
    try:
        for step in STEPS:
            for _ in range(rounds):
                improved = False
                for n in names:
                    cands = []
                    for sgn in (1.0, -1.0):
                        v = cur[n] * 2.0 ** (sgn * step)
                        if BOUNDS[0] <= v <= BOUNDS[1]:
                            cands.append({**cur, n: v})
                    costs = mapper(_eval, [(controller, c) for c in cands])
                    evals += len(cands)
                    for c, j in zip(cands, costs, strict=True):
                        if j < best:
                            best, cur, improved = j, c, True
                    log(f'  step x{2 ** step:.3g} {n}: cost {best:.5g} mm')
                if not improved:
                    break
    finally:
        if pool:
            pool.close()
            pool.join()
    wall = time.monotonic() - t0
    log(f'{controller}: cost {best:.5g} mm after {evals} evaluations in {wall:.0f} s: {cur}')
    return cur, best, evals, wall


def run(args):
    if args.workers < 1 or args.rounds < 1:
        raise UsageError('--workers and --rounds must be >= 1')
    from eha_bringup import gainsets
    cur, best, evals, wall = tune(args.controller, args.workers, args.rounds)
    out = args.out or f'gains_tuned_{args.controller}.yaml'
    rounded = {k: float(f'{v:.4g}') for k, v in cur.items()}
    gainsets.write(out, 'tuned', f'eha tune --controller {args.controller}: training cost '
                   f'{best:.4g} mm, {evals} evaluations, {wall:.0f} s',
                   {args.controller: rounded})
    print(f'wrote {out}')
    return 0
