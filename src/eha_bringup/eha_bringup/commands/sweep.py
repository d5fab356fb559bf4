"""Many seeded runs per controller: random model mismatch and noise (a profile's random draw).

eha sweep [--controllers C ...] [--profile realistic] [--runs N] [--seed S]
          [--trajectories T ...] [--cases K ...] [--duration D] [--gains NAME|FILE]
          [--workers W] [--scheduler pool|local|tcp://H:P] [--quiet] [--out DIR]

Run i (0 <= i < N) uses ``run_seed(S, i)`` for the profile's mismatch draw and its noise, the
same for every controller, trajectory and case (paired comparison). Prints, per controller,
trajectory and case, the median / p95 / worst eRMS, ea and emax (mm, true position, 0 to the
end); with ``--out`` writes ``sweep.md``, ``sweep_runs.csv``, ``sweep_stats.csv``,
``sweep.json`` and a box plot ``sweep_erms.png``.
"""

import argparse
import csv
import json
import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from eha_bringup import batch, gainsets, jit_engine, system
from eha_bringup.batch import map_runs
from eha_bringup.commands import UsageError
from eha_bringup.commands.options import check_duration, load_gains, resolve_gains
from eha_bringup.commands.tune import RESERVED_SEEDS
from eha_bringup.scenarios import get_scenario
from eha_bringup.system import PROFILES
from eha_bringup.twin import alarm_outcome
from eha_common import registry

METRICS = ('erms', 'ea', 'emax')

#: {(controller, trajectory, case, run i): {seed, erms, ea, emax, alarm fields}}
Results = dict[tuple[str, str, str, int], dict[str, Any]]
#: {(controller, trajectory, case): {metric: {median, p95, worst}, 'alarms': {...}}}
Stats = dict[tuple[str, str, str], dict[str, dict[str, Any]]]


def run_seed(seed: int, i: int) -> int:
    """The seed of run ``i`` of a sweep seeded ``seed``: never one of the training draws
    (any seed of tune.RESERVED_SEEDS, the pools ``--draws`` takes them from), so a sweep
    evaluates on worlds tuning has not seen."""
    s = int((int(seed) * 100003 + int(i)) % (2 ** 31 - 1))
    while s in RESERVED_SEEDS:
        s = (s + 2 ** 30) % (2 ** 31 - 1)
    return s


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument('--controllers', nargs='+', default=list(registry.controller_names()),
                   choices=registry.controller_names())
    p.add_argument('--profile', default='realistic', choices=PROFILES)
    p.add_argument('--runs', type=int, default=10)
    p.add_argument('--seed', type=int, default=0)
    p.add_argument('--trajectories', nargs='+', default=list(registry.TRAJECTORIES),
                   choices=registry.TRAJECTORIES)
    p.add_argument('--cases', nargs='+', default=['case1', 'case2'],
                   choices=registry.CASE_NAMES)
    p.add_argument('--duration', type=float, default=None, help='seconds (default 30)')
    p.add_argument('--gains', default=None, metavar='NAME|FILE',
                   help='gain set or file (default: the set tuned for the profile; printed: '
                        'the Section 4.1 gains)')
    batch.add_arguments(p)
    p.add_argument('--out', default=None, metavar='DIR')


def _one(job: tuple[str, str, str, int, int, str, float | None, str | Path]
         ) -> tuple[tuple[str, str, str, int], dict[str, Any]]:
    controller, traj, case, i, seed, profile, duration, gains_file = job
    s = run_seed(seed, i)
    sections = (system.profile_sections(profile, s, random_mismatch=True),)
    gains = gainsets.load(gains_file, controller)
    sc = get_scenario(traj, case)
    alarm: dict[str, Any] = {'false_alarm': False, 't_alarm': None, 'delay': None, 'isolated': None}
    try:
        with np.errstate(all='ignore'):
            res = jit_engine.run(controller, sc, gains, duration, sections=sections,
                                 monitor=True)
        m = res.metrics()['full']
        alarm.update(alarm_outcome(res.data, sc.t_fault, registry.CASES[case].fault))
    except (ValueError, FloatingPointError):
        m = {k: math.inf for k in METRICS}
    return (controller, traj, case, i), {'seed': s, **{k: float(m[k]) for k in METRICS},
                                         **alarm}


def sweep(controllers: Sequence[str], trajectories: Sequence[str], cases: Sequence[str],
          runs: int, seed: int, profile: str = 'realistic', duration: float | None = None,
          gains_file: str | None = None, workers: int = 2) -> Results:
    """{(controller, trajectory, case, i): {seed, erms, ea, emax}}; ``gains_file`` None:
    the set tuned for ``profile`` (gainsets.default_name)."""
    name = gainsets.resolve(gains_file, profile)
    jobs = [(c, t, k, i, seed, profile, duration, name) for c in controllers
            for t in trajectories for k in cases for i in range(runs)]
    return dict(map_runs(_one, jobs, workers))


def statistics(results: Results) -> Stats:
    """{(controller, trajectory, case): {metric: {median, p95, worst}}}."""
    groups: dict[tuple[str, str, str], list[dict[str, Any]]] = {}
    for (c, t, k, _i), m in results.items():
        groups.setdefault((c, t, k), []).append(m)
    stats: Stats = {}
    for key, ms in groups.items():
        stats[key] = {}
        for metric in METRICS:
            x = np.array([m[metric] for m in ms])
            stats[key][metric] = {'median': float(np.median(x)),
                                  'p95': float(np.percentile(x, 95)),
                                  'worst': float(np.max(x))}
        false = sum(1 for m in ms if m.get('false_alarm'))
        delays = [m['delay'] for m in ms if m.get('delay') is not None]
        stats[key]['alarms'] = {
            'runs': len(ms), 'false_alarms': false, 'false_alarm_rate': false / len(ms),
            'detected': len(delays), 'isolated': sum(1 for m in ms if m.get('correct')),
            'delay_median': float(np.median(delays)) if delays else None,
            'delay_p95': float(np.percentile(delays, 95)) if delays else None}
    return stats


def _s(x: float | None) -> str:
    return '-' if x is None else f'{x:.3f}'


def markdown(stats: Stats, runs: int, seed: int, profile: str,
             gains: str | None = None) -> str:
    lines = [f'### eha sweep: {runs} runs, seed {seed}, profile {profile}'
             + (f', gains {gainsets.describe(gains)}' if gains is not None else '')
             + ' (mm, full window)', '',
             *([gainsets.PRINTED_NOTE, ''] if gains is not None and gainsets.is_printed(gains)
               else []),
             '| Controller | Trajectory | Case | eRMS median | eRMS p95 | eRMS worst | '
             'ea median | ea p95 | ea worst | emax median | emax p95 | emax worst |',
             '|---|---|---|' + '---|' * 9]
    for (c, t, k), s in stats.items():
        cells = [f'{s[m][q]:.4f}' for m in METRICS for q in ('median', 'p95', 'worst')]
        lines.append(f'| {registry.label(c)} | {t} | {k} | ' + ' | '.join(cells) + ' |')
    lines += ['', '### Fault monitor: false alarms (an alarm before the fault, or in a case '
              'without one) and detections', '',
              '| Controller | Trajectory | Case | runs | false alarms | rate | detected | '
              'isolated as the case\'s type | delay median [s] | delay p95 [s] |',
              '|---|---|---|---|---|---|---|---|---|---|']
    for (c, t, k), s in stats.items():
        a = s['alarms']
        has_fault = registry.CASES[k].fault is not None
        lines.append(f'| {registry.label(c)} | {t} | {k} | {a["runs"]} | {a["false_alarms"]} | '
                     f'{100 * a["false_alarm_rate"]:.1f} % | '
                     + (f'{a["detected"]} | {a["isolated"]} | {_s(a["delay_median"])} | '
                        f'{_s(a["delay_p95"])} |' if has_fault else '- | - | - | - |'))
    return '\n'.join(lines) + '\n'


def boxplot(results: Results, path: Path) -> None:
    import matplotlib  # local: heavy (matplotlib, 0.4-1.2 s), figures only
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt  # local: as above (matplotlib)
    groups: dict[tuple[str, str, str], list[float]] = {}
    for (c, t, k, _i), m in results.items():
        groups.setdefault((c, t, k), []).append(m['erms'])
    labels = [f'{registry.label(c)}\n{t} {k}' for c, t, k in groups]
    fig, ax = plt.subplots(figsize=(max(6, 1.2 * len(groups)), 4))
    ax.boxplot([np.clip(v, 1e-6, 1e6) for v in groups.values()], whis=(5, 95))
    ax.set_xticks(range(1, len(labels) + 1), labels, fontsize=7)
    ax.set_yscale('log')
    ax.set_ylabel('eRMS [mm]')
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def write(out: str | Path, results: Results, stats: Stats, runs: int, seed: int,
          profile: str, gains: str | None = None) -> None:
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    (out / 'sweep.md').write_text(markdown(stats, runs, seed, profile, gains))
    with open(out / 'sweep_runs.csv', 'w', newline='') as f:
        w = csv.writer(f)
        w.writerow(['controller', 'trajectory', 'case', 'run', 'seed', *METRICS,
                    'false_alarm', 't_alarm', 'delay', 'isolated'])
        for (c, t, k, i), m in sorted(results.items()):
            w.writerow([c, t, k, i, m['seed'], *(m[x] for x in METRICS),
                        int(bool(m.get('false_alarm'))), m.get('t_alarm'), m.get('delay'),
                        m.get('isolated')])
    with open(out / 'sweep_stats.csv', 'w', newline='') as f:
        w = csv.writer(f)
        w.writerow(['controller', 'trajectory', 'case', 'metric', 'median', 'p95', 'worst'])
        for (c, t, k), s in stats.items():
            for metric in METRICS:
                w.writerow([c, t, k, metric, s[metric]['median'], s[metric]['p95'],
                            s[metric]['worst']])
    (out / 'sweep.json').write_text(json.dumps(
        {'runs': runs, 'seed': seed, 'profile': profile, 'gains': gains,
         'stats': {'|'.join(k): v for k, v in stats.items()},
         'results': {'|'.join(map(str, k)): v for k, v in results.items()}}, indent=1))
    boxplot(results, out / 'sweep_erms.png')


def run(args: argparse.Namespace) -> int:
    if args.runs < 1 or args.workers < 1:
        raise UsageError('--runs and --workers must be >= 1')
    if args.duration is not None:
        check_duration(args.duration)
    args.gains = resolve_gains(args)
    for c in args.controllers:
        load_gains(args.gains, c)
    results = sweep(args.controllers, args.trajectories, args.cases, args.runs, args.seed,
                    args.profile, args.duration, args.gains, args.workers)
    stats = statistics(results)
    print(markdown(stats, args.runs, args.seed, args.profile, args.gains))
    if args.out:
        write(args.out, results, stats, args.runs, args.seed, args.profile, args.gains)
        print(f'wrote {args.out}/sweep.md, sweep_runs.csv, sweep_stats.csv, sweep.json, '
              'sweep_erms.png')
    return 0
