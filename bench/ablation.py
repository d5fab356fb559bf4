"""Ablation of the proposed controller on the four canonical runs (vfs/ramp x case1/case2):
with/without the actor-critic term and with/without the alpha2 feed-forward. Prints a
markdown table (mm, full 0-30 s window, and t >= 1 s).

    source tools/env.sh && python bench/ablation.py [--duration S]
"""

import argparse
from multiprocessing import Pool

from eha_bringup.engine import run_in_process
from eha_bringup.scenarios import get_scenario
from eha_controller.gains import ControllerGains

VARIANTS = [
    ('AC on, FF on', dict(use_actor_critic=True, alpha2_feedforward=True)),
    ('AC off, FF on', dict(use_actor_critic=False, alpha2_feedforward=True)),
    ('AC on, FF off (default)', dict(use_actor_critic=True, alpha2_feedforward=False)),
    ('AC off, FF off', dict(use_actor_critic=False, alpha2_feedforward=False)),
]
RUNS = [(t, c) for c in ('case1', 'case2') for t in ('vfs', 'ramp')]


def _job(args):
    label, changes, traj, case, duration = args
    r = run_in_process('proposed', get_scenario(traj, case), ControllerGains(**changes),
                       duration)
    nn = max(abs(x) for x in (r.wa_norm - r.wa_norm[0]))
    return label, traj, case, r.metrics(), nn


def main():
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument('--duration', type=float, default=None)
    ap.add_argument('--workers', type=int, default=2)
    args = ap.parse_args()
    jobs = [(lab, ch, t, c, args.duration) for lab, ch in VARIANTS for t, c in RUNS]
    with Pool(args.workers) as pool:
        out = pool.map(_job, jobs)
    print('| variant | run | eRMS | ea | emax | eRMS t>=1s | max drift of |wa| |')
    print('|---|---|---|---|---|---|---|')
    for label, traj, case, m, nn in out:
        f, g = m['full'], m['from_1s']
        print(f'| {label} | {traj} {case} | {f["erms"]:.5f} | {f["ea"]:.5f} | '
              f'{f["emax"]:.5f} | {g["erms"]:.5f} | {nn:.3g} |')


if __name__ == '__main__':
    main()
