"""Tolerance curves: degradation against fault severity for every controller and fault type.

eha tolerance [--out DIR] [--profile P] [--controllers C ...] [--seeds N] [--types T ...]
              [--trajectories T ...] [--post S] [--gains NAME|FILE] [--workers W]

For every controller x fault type, the severity (eha_bringup.tolerance.SEVERITIES: factors
on the fault's case, a log axis of >= 12 points from unnoticeable to loss of tracking) is
swept; every run is scored against its fault-free twin (same seed, profile, gains,
trajectory; one twin per controller x trajectory x seed): degradation = post-fault eRMS /
twin's eRMS over [onset, onset + POST]. Writes tolerance.json, tolerance.md (the tolerance
margins: the severity at which the median degradation passes 2x) and
figures/tolerance_<type>.png (median and p5-p95 band against the physical magnitude).
"""

import argparse
import json
import math
import time
from pathlib import Path
from typing import Any

import numpy as np

from eha_bringup import batch
from eha_bringup import tolerance as tol
from eha_bringup.commands import UsageError
from eha_bringup.commands.options import check_duration, load_gains
from eha_bringup.system import PROFILES
from eha_bringup.tolerance import POST, SEVERITIES
from eha_common import registry

PAPER_CONTROLLERS = ('dbc', 'bsmcdo', 'proposed')

#: {(fault type, controller, trajectory): curve (eha_bringup.tolerance.curves)}
Curves = dict[tuple[str, str, str], dict[str, Any]]


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument('--out', default='reports/tolerance', metavar='DIR')
    p.add_argument('--profile', default='realistic', choices=PROFILES,
                   help='realistic (default: --seeds random draws per point) or ideal (no '
                        'randomness: one run per point)')
    p.add_argument('--controllers', nargs='+', default=list(PAPER_CONTROLLERS),
                   choices=registry.controller_names())
    p.add_argument('--seeds', type=int, default=20, help='runs per point (not in ideal)')
    p.add_argument('--seed', type=int, default=0, help="base seed (eha sweep's run_seed)")
    p.add_argument('--types', nargs='+', default=list(SEVERITIES), choices=list(SEVERITIES))
    p.add_argument('--trajectories', nargs='+', default=['vfs'],
                   choices=registry.TRAJECTORIES)
    p.add_argument('--post', type=float, default=POST,
                   help=f's scored after the 10 s onset (default {POST:g}; run = onset + post)')
    p.add_argument('--gains', default='tuned', metavar='NAME|FILE')
    batch.add_arguments(p)


def _num(x: float | None, fmt: str = '{:.3g}') -> str:
    if x is None:
        return '-'
    if isinstance(x, float) and math.isinf(x):
        return 'inf'
    return fmt.format(x)


def markdown(curves: Curves, meta: dict[str, Any]) -> str:
    controllers = [c for c in registry.controller_names()
                   if any(k[1] == c for k in curves)]
    trajs = sorted({k[2] for k in curves})
    lines = [f'### Tolerance margins: the fault magnitude at which the median degradation '
             f'passes {tol.MARGIN:g}x', '',
             f'Profile {meta["profile"]}, {meta["runs_per_point"]} run(s) per point, gains '
             f'{meta["gains"]}, onset {tol.ONSET:g} s, scored over {meta["post"]:g} s after '
             f'it against the fault-free twin (`eha tolerance`; "> max": never within the '
             'grid). In parentheses: the severity factor on the case.', '',
             '| fault type (magnitude) | trajectory | case at severity 1 | '
             + ' | '.join(map(registry.label, controllers)) + ' |',
             '|---|---|---|' + '---|' * len(controllers)]
    for ftype in tol.SEVERITIES:
        for tr in trajs:
            if not any(k[0] == ftype and k[2] == tr for k in curves):
                continue
            cells = []
            for c in controllers:
                cv = curves.get((ftype, c, tr))
                if cv is None:
                    cells.append('-')
                elif cv['margin'] is None:
                    cells.append(f'> {cv["magnitude"][-1]:.3g}')
                else:
                    cells.append(f'{cv["margin_magnitude"]:.3g} ({cv["margin"]:.3g})')
            lines.append(f'| {ftype} ({tol.UNITS[ftype]}) | {tr} | '
                         f'{tol.magnitude(ftype, 1.0):.3g} | ' + ' | '.join(cells) + ' |')
    lines += ['', 'Paper\'s printed Cf0 on the leakage axis: '
              + '; '.join(f'{k}: severity {tol.severity_of("leakage", v):.3g}'
                          for k, v in tol.PAPER_CF0.items()) + '.', '']
    for key, cv in sorted(curves.items()):
        ftype, c, tr = key
        lines += [f'#### {ftype}, {registry.label(c)}, {tr}', '',
                  f'| {tol.UNITS[ftype]} | severity | median | p5 | p95 | recovered |',
                  '|---|---|---|---|---|---|']
        for i, x in enumerate(cv['severity']):
            lines.append(f'| {cv["magnitude"][i]:.3g} | {x:.3g} | {_num(cv["median"][i])} | '
                         f'{_num(cv["p5"][i])} | {_num(cv["p95"][i])} | '
                         f'{100 * cv["recovered"][i]:.0f} % |')
        lines.append('')
    return '\n'.join(lines) + '\n'


def figures(curves: Curves, out: str | Path) -> list[Path]:
    import matplotlib  # local: heavy (matplotlib, 0.4-1.2 s), figures only
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt  # local: as above (matplotlib)
    paths = []
    trajs = sorted({k[2] for k in curves})
    for ftype in tol.SEVERITIES:
        keys = [k for k in curves if k[0] == ftype]
        if not keys:
            continue
        fig, axs = plt.subplots(1, len(trajs), figsize=(6.5 * len(trajs), 4), squeeze=False)
        for ax, tr in zip(axs[0], trajs, strict=True):
            for c in registry.controller_names():
                cv = curves.get((ftype, c, tr))
                if cv is None:
                    continue
                x = np.array(cv['magnitude'])
                cap = 1e4
                med = np.clip(cv['median'], None, cap)
                line, = ax.plot(x, med, marker='o', ms=3, label=registry.label(c))
                ax.fill_between(x, np.clip(cv['p5'], None, cap), np.clip(cv['p95'], None, cap),
                                color=line.get_color(), alpha=0.2, lw=0)
            ax.axhline(tol.MARGIN, color='k', ls=':', lw=1, label=f'{tol.MARGIN:g}x (margin)')
            ax.axvline(tol.magnitude(ftype, 1.0), color='grey', ls='--', lw=0.8,
                       label=f'case {tol.CASE_OF[ftype]}')
            if ftype == 'leakage':
                for (name, v), col in zip(tol.PAPER_CF0.items(), ('tab:red', 'tab:purple'),
                                          strict=True):
                    ax.axvline(v, color=col, ls='-.', lw=1, label=f"paper's Cf0 {name}")
            ax.set_xscale('log')
            ax.set_yscale('log')
            ax.set_xlabel(tol.UNITS[ftype])
            ax.set_ylabel('degradation (post-fault eRMS / twin)')
            ax.set_title(f'{ftype}, {tr}')
            ax.grid(True, which='major', alpha=0.3)
            ax.legend(fontsize=7, loc='upper left')
        fig.tight_layout()
        p = Path(out) / 'figures' / f'tolerance_{ftype}.png'
        fig.savefig(p, dpi=100)
        plt.close(fig)
        paths.append(p)
    return paths


def run(args: argparse.Namespace) -> int:
    if args.seeds < 1 or args.workers < 1:
        raise UsageError('--seeds and --workers must be >= 1')
    if not math.isfinite(args.post) or args.post <= 0:
        raise UsageError(f'--post must be finite and > 0, got {args.post}')
    check_duration(tol.ONSET + args.post)
    for c in args.controllers:
        load_gains(args.gains, c)        # refuse a bad gain file before running anything
    start = time.monotonic()
    results = tol.sweep(args.controllers, args.trajectories, args.types, args.profile,
                        args.seeds, args.seed, args.gains, args.post, args.workers)
    wall = time.monotonic() - start
    curves = tol.curves(results)
    runs = len(tol.seeds_of(args.profile, args.seeds, args.seed))
    meta = {'profile': args.profile, 'runs_per_point': runs, 'gains': args.gains,
            'post': args.post, 'onset': tol.ONSET, 'controllers': args.controllers,
            'trajectories': args.trajectories, 'types': args.types,
            'runs': len(results) + len(args.controllers) * len(args.trajectories) * runs,
            'wall_s': wall, 'workers': args.workers, 'margin_level': tol.MARGIN,
            'paper_cf0': {k: {'cf0': v, 'severity': tol.severity_of('leakage', v)}
                          for k, v in tol.PAPER_CF0.items()}}
    out = Path(args.out)
    (out / 'figures').mkdir(parents=True, exist_ok=True)
    md = markdown(curves, meta)
    (out / 'tolerance.md').write_text('# Tolerance curves\n\n' + md + ''.join(
        f'![{p.stem}](figures/{p.name})\n' for p in figures(curves, out)))

    def clean(v: Any) -> Any:
        if isinstance(v, float) and not math.isfinite(v):
            return None if math.isnan(v) else 'inf'
        if isinstance(v, list):
            return [clean(x) for x in v]
        return v
    (out / 'tolerance.json').write_text(json.dumps(
        {'meta': meta, 'curves': {'|'.join(k): {n: clean(v) for n, v in cv.items()}
                                  for k, cv in curves.items()}}, indent=1))
    print(md.split('\n####')[0])
    print(f'{meta["runs"]} runs in {wall:.0f} s ({args.workers} workers); wrote '
          f'{out}/tolerance.md, tolerance.json, figures/tolerance_<type>.png')
    return 0
