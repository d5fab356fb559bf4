"""The evaluation table of gain files of one controller side by side (docs/scale.md: the
coordinate descent against the Optuna samplers at the same budget of training runs).

python bench/tune_compare.py --controller dbc LABEL=FILE [LABEL=FILE ...]
                             [--profiles ideal realistic] [--workers 2]

Per profile (evaluation worlds: the set mismatch and seed 0, never a training draw), every
trajectory (the held-out ones marked) x case: the full-window eRMS [mm] of each gain file,
then the mean over the paper's trajectories and over the held-out ones, and each file's
description (its training cost and number of evaluations, written by eha tune).
"""

import argparse
import os

import numpy as np
from eha_bringup.commands.options import profile_sections
from eha_bringup.commands.sim import GainsOf, run_table

from eha_bringup import batch, gainsets
from eha_common import registry


def main():
    p = argparse.ArgumentParser()
    p.add_argument('--controller', required=True, choices=registry.controller_names())
    p.add_argument('files', nargs='+', metavar='LABEL=FILE')
    p.add_argument('--profiles', nargs='+', default=['ideal', 'realistic'])
    p.add_argument('--workers', type=int, default=2)
    a = p.parse_args()
    files = dict(f.split('=', 1) for f in a.files)
    print(f'load before: {os.getloadavg()}')
    for label, path in files.items():
        print(f'- {label}: {gainsets.read(path).get("description", "")} '
              f'{gainsets.read(path)["controllers"][a.controller]}')
    with batch.session('pool', a.workers, progress=False):
        for profile in a.profiles:
            tables = {label: run_table(GainsOf(path), None, a.workers,
                                       profile_sections(profile, 0),
                                       controllers=[a.controller])
                      for label, path in files.items()}
            print(f'\n### {registry.label(a.controller)}, profile {profile}: eRMS [mm], '
                  'full window\n')
            print('| Trajectory | Case | ' + ' | '.join(files) + ' |')
            print('|---|---|' + '---|' * len(files))
            sums = {label: {True: [], False: []} for label in files}
            for traj in registry.TRAJECTORIES:
                held = registry.held_out(traj)
                for case in registry.CASE_NAMES:
                    cells = []
                    for label in files:
                        e = tables[label][(a.controller, traj, case)]['full']['erms']
                        sums[label][held].append(e)
                        cells.append(f'{e:.4f}')
                    print(f'| {traj}{" (held out)" if held else ""} | {case} | '
                          + ' | '.join(cells) + ' |')
            for held, name in ((False, 'mean, paper trajectories'),
                               (True, 'mean, held-out trajectories')):
                print(f'| **{name}** | | ' + ' | '.join(
                    f'**{np.mean(sums[label][held]):.4f}**' for label in files) + ' |')
    print(f'\nload after: {os.getloadavg()}')


if __name__ == '__main__':
    main()
