"""Ablation of the proposed controller on the four canonical runs (vfs/ramp x case1/case2):
with/without the actor-critic term, the alpha2 feed-forward, and each disturbance observer
(``DO off``: its kappa set to 1e-6 1/s, so its estimate stays ~0). Prints a markdown table
(mm, full 0-30 s window, and t >= 1 s).

    source tools/env.sh && python bench/ablation.py [--duration S] [--profile realistic]
        [--mismatch-only] [--gains NAME|FILE] [--seed S]

``--profile realistic``: sensing, servo valve and the set model mismatch; ``--mismatch-only``:
the realistic profile's nominal-model mismatch alone (ideal sensing and valve).
"""

import argparse
from multiprocessing import Pool

from eha_bringup.engine import run_in_process
from eha_bringup.scenarios import get_scenario

from eha_bringup import gainsets, system

VARIANTS = [
    ('AC on, FF on', dict(use_actor_critic=True, alpha2_feedforward=True)),
    ('AC off, FF on', dict(use_actor_critic=False, alpha2_feedforward=True)),
    ('AC on, FF off (default)', dict(use_actor_critic=True, alpha2_feedforward=False)),
    ('AC off, FF off', dict(use_actor_critic=False, alpha2_feedforward=False)),
    ('AC on, mismatched DO off', dict(kappa1=1e-6)),
    ('AC on, matched DO off', dict(kappa2=1e-6)),
]
RUNS = [(t, c) for c in ('case1', 'case2') for t in ('vfs', 'ramp')]


def _sections(profile, seed, mismatch_only):
    s = system.profile_sections(profile, seed)
    if mismatch_only and s:
        s['plant'] = {'seed': seed}
    return (s,) if s else ()


def _job(args):
    label, changes, traj, case, duration, profile, seed, mismatch_only, gains = args
    g = gainsets.load(gains, 'proposed').replace(**changes)
    r = run_in_process('proposed', get_scenario(traj, case), g, duration,
                       sections=_sections(profile, seed, mismatch_only))
    nn = max(abs(x) for x in (r.wa_norm - r.wa_norm[0]))
    return label, traj, case, r.metrics(), nn


def main():
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument('--duration', type=float, default=None)
    ap.add_argument('--workers', type=int, default=2)
    ap.add_argument('--profile', default='ideal', choices=system.PROFILES)
    ap.add_argument('--mismatch-only', action='store_true')
    ap.add_argument('--gains', default=None)
    ap.add_argument('--seed', type=int, default=0)
    args = ap.parse_args()
    jobs = [(lab, ch, t, c, args.duration, args.profile, args.seed, args.mismatch_only,
             args.gains) for lab, ch in VARIANTS for t, c in RUNS]
    with Pool(args.workers) as pool:
        out = pool.map(_job, jobs)
    print(f'profile {args.profile}{" (mismatch only)" if args.mismatch_only else ""}, '
          f'gains {args.gains or "default"}')
    print()
    print('| variant | run | eRMS | ea | emax | eRMS t>=1s | max drift of |wa| |')
    print('|---|---|---|---|---|---|---|')
    for label, traj, case, m, nn in out:
        f, l1 = m['full'], m['from_1s']
        print(f'| {label} | {traj} {case} | {f["erms"]:.5f} | {f["ea"]:.5f} | '
              f'{f["emax"]:.5f} | {l1["erms"]:.5f} | {nn:.3g} |')


if __name__ == '__main__':
    main()
