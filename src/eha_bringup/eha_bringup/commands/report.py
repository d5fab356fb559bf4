"""Regenerate the comparison (docs/comparison.md) with one command.

eha report [--out DIR] [--doc FILE] [--profiles P ...] [--duration S] [--workers W]
           [--seeds S ...] [--no-faults] [--no-ablation] [--no-tolerance]

On the jitted engine, for each profile (default: every one of system.PROFILES) with its
default gain set (the one ``eha tune`` tuned for it, gainsets.default_name):
- every controller x trajectory (the held-out ones beside vfs and ramp) x case1/case2, with a
  motionless piston's error beside and the valve command's statistics (RMS, max |u|,
  fraction of clamped samples);
- every fault case on vfs and ramp, each paired with its fault-free twin (case1, same seed):
  post-fault eRMS over the twin's on the same window (t >= onset), which controller degrades
  least under which fault;
- the paper's Tables 2-3 next to ours (as ``eha sim --vs-paper``, the Section 4.1 set in
  ``ideal`` among them), each of the text's claims beside the metric it claims;
- the actor-critic ablation (AC on/off) in the most physical profile there is (``bench``,
  else ``realistic``) over the noise seeds ``--seeds`` (never a training seed);
- the tolerance curves of ``eha tolerance`` when that command exists (the hook
  :func:`tolerance`), its figures and margins under DIR/tolerance.

Writes DIR (default docs/results): report.json, tables_<profile>.md, erms_<profile>.png,
faults_<profile>.png (the tables and figures of eha_bringup.comparison); and FILE (default
docs/comparison.md), whose text below the marker line ``MARKER`` (hand-written notes) it
keeps.
"""

import argparse
import json
import math
import os
import subprocess
import sys
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np
from eha_analysis.metrics import tracking_metrics

from eha_analysis import paper_tables
from eha_bringup import batch, cli, gainsets, jit_engine, system
from eha_bringup.batch import map_runs
from eha_bringup.commands import COMMANDS, UsageError
from eha_bringup.commands.options import check_duration
from eha_bringup.commands.sim import motionless
from eha_bringup.commands.tune import RESERVED_SEEDS
from eha_bringup.comparison import (
    ABLATION,
    MAIN_CASES,
    ablation_profile,
    ablation_summary,
    fault_cases,
    fault_table,
    figure_faults,
    figure_main,
    main_table,
    onset_of,
    over_still,
    paper_order_holds,
)
from eha_bringup.scenarios import get_scenario
from eha_bringup.system import PROFILES
from eha_common import registry

#: one run of the report: (key, controller, trajectory, case, gain set, gain changes, profile,
#: seed, duration, fault onset)
Job = tuple[tuple[Any, ...], str, str, str, str, dict[str, Any], str, int, float | None,
            float | None]
#: {key: {erms, ea, emax, ...} or {'diverged': reason}} (comparison's results)
Results = dict[tuple[Any, ...], dict[str, Any]]

#: the text below this line of the document is hand-written and kept by ``eha report``
MARKER = '<!-- hand-written notes below: kept by `eha report` -->'


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument('--out', default='docs/results', metavar='DIR',
                   help='tables, JSON and figures (default docs/results)')
    p.add_argument('--doc', default='docs/comparison.md', metavar='FILE',
                   help='the comparison document to write (default docs/comparison.md)')
    p.add_argument('--profiles', nargs='+', default=list(PROFILES), choices=PROFILES)
    p.add_argument('--duration', type=float, default=None, help='seconds (default 30)')
    batch.add_arguments(p)
    p.add_argument('--seed', type=int, default=0,
                   help='the noise seed of the tables (default 0; not a training seed)')
    p.add_argument('--seeds', type=int, nargs='+', default=[0, 1, 2],
                   help='noise seeds of the ablation (default 0 1 2)')
    p.add_argument('--no-faults', action='store_true', help='skip the fault cases')
    p.add_argument('--no-ablation', action='store_true', help='skip the ablation')
    p.add_argument('--no-tolerance', action='store_true', help='skip eha tolerance')


# --- the runs -----------------------------------------------------------------------------

def _job(job: Job) -> tuple[tuple[Any, ...], dict[str, Any]]:
    """One run on the jitted engine: (key, {erms, ea, emax, erms_after, u_rms, u_max,
    clamped}) or (key, {'diverged': reason})."""
    key, controller, traj, case, gains_name, changes, profile, seed, duration, onset = job
    gains = gainsets.load(gains_name, controller).replace(**changes)
    try:
        with np.errstate(all='ignore'):
            r = jit_engine.run(controller, get_scenario(traj, case), gains, duration,
                               sections=(system.profile_sections(profile, seed),))
            t, e, u = r.data['t'], np.asarray(r.e), np.asarray(r.data['u'])
            m = tracking_metrics(t, e, onset)
    except (ValueError, FloatingPointError, ZeroDivisionError) as exc:
        return key, {'diverged': str(exc).splitlines()[0]}
    full = m['full']
    if not all(math.isfinite(full[k]) for k in ('erms', 'ea', 'emax')):
        return key, {'diverged': 'non-finite error'}
    out: dict[str, Any] = {k: float(full[k]) for k in ('erms', 'ea', 'emax')}
    if onset is not None:
        out['erms_after'] = float(m['post_fault']['erms'])
    out.update(u_rms=float(np.sqrt(np.mean(u ** 2))), u_max=float(np.max(np.abs(u))),
               clamped=float(np.mean(np.abs(u) >= gains.u_max - 1e-12)))
    return key, out


def _map(jobs: Sequence[Job], workers: int) -> Results:
    return dict(map_runs(_job, jobs, workers))


def plan(profiles: Sequence[str], duration: float | None = None, seed: int = 0,
         seeds: Sequence[int] = (0, 1, 2), faults: bool = True,
         ablation: bool = True) -> list[Job]:
    """[(section, job)] of every run of the report."""
    controllers = [c.name for c in registry.BUILTIN_CONTROLLERS]
    jobs: list[Job] = []
    for profile in profiles:
        name = gainsets.default_name(profile)
        runs = [(t, k) for k in MAIN_CASES for t in registry.TRAJECTORIES]
        if faults:
            runs += [(t, k) for k in fault_cases() for t in registry.PAPER_TRAJECTORIES]
        for traj, case in runs:
            for c in controllers:
                jobs.append((('main', profile, c, traj, case), c, traj, case, name, {},
                             profile, seed, duration, onset_of(case)))
    if 'ideal' in profiles:
        for case, traj in paper_tables.TABLES:
            for c in paper_tables.CONTROLLERS:
                jobs.append((('printed', 'ideal', c, traj, case), c, traj, case, 'printed', {},
                             'ideal', seed, duration, onset_of(case)))
    if ablation:
        profile = ablation_profile(profiles)
        name = gainsets.default_name(profile)
        for label, changes in ABLATION:
            for s in seeds:
                for case in MAIN_CASES:
                    for traj in registry.TRAJECTORIES:
                        jobs.append((('ablation', profile, label, traj, case, s), 'proposed',
                                     traj, case, name, changes, profile, s, duration,
                                     onset_of(case)))
    return jobs


# --- the hook for eha tolerance -------------------------------------------------------------

def tolerance(out: str | Path, log: Callable[[str], None] = print
              ) -> tuple[list[Path], list[Path]] | None:
    """HOOK (issue 19 item 4): the tolerance curves of ``eha tolerance --out OUT``, when that
    command is part of this build; returns (markdown files, figures) it wrote, or None when
    there is no such command yet (the document then says so)."""
    if 'tolerance' not in COMMANDS:
        return None
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    log(f'eha report: eha tolerance --out {out}')
    rc = cli.main(['tolerance', '--out', str(out)])
    if rc != 0:
        raise UsageError(f'eha tolerance --out {out} exited {rc}')
    return sorted(out.glob('*.md')), sorted(out.rglob('*.png'))


# --- the document ---------------------------------------------------------------------------

def _rel(path: str | Path, doc: str | Path) -> str:
    return os.path.relpath(Path(path).resolve(), Path(doc).resolve().parent)


def _kept(doc: str | Path) -> str:
    """The hand-written part of the existing document (from the marker line on)."""
    p = Path(doc)
    if not p.is_file():
        return MARKER + '\n'
    text = p.read_text()
    i = text.find(MARKER)
    return text[i:] if i >= 0 else MARKER + '\n'


def _commit() -> str:
    try:
        return subprocess.run(['git', 'rev-parse', '--short', 'HEAD'], capture_output=True,
                              text=True, timeout=10).stdout.strip() or 'unknown'
    except (OSError, subprocess.SubprocessError):
        return 'unknown'


def document(ctx: dict[str, Any]) -> str:
    """The text of docs/comparison.md from the report's context (dict)."""
    res, doc = ctx['results'], ctx['doc']
    held = ', '.join(registry.HELD_OUT_TRAJECTORIES)
    out = ['# Comparison of the controllers (issue 19; regenerated by `eha report`)', '',
           f'Generated by `{ctx["command"]}` on {ctx["date"]} (commit {ctx["commit"]}, '
           f'{ctx["runs"]} runs on the jitted engine in {ctx["wall"]:.0f} s wall with '
           f'{ctx["workers"]} workers). Do not edit above the marker line: the command '
           'rewrites it.', '',
           f'eRMS / ea / emax in mm of the true position, 0 to the end of the '
           f'{ctx["duration"]:g} s runs. Every '
           'profile runs with its default gain set, the one the shared procedure (`eha tune`, '
           'training worlds only: the ideal profile and random realistic draws, or bench '
           'draws, vfs and ramp, case1 and, where the set says so, a fault case of another '
           f'severity) tuned for it; the held-out trajectories ({held}) and the evaluation '
           f'seed ({ctx["seed"]}) are never seen in training. A motionless piston '
           '(z = z_d(0)) is the do-nothing reference of every table. How each set was '
           'tuned (its gain file\'s description):', '']
    for name in dict.fromkeys(gainsets.default_name(p) for p in ctx['profiles']):
        desc = ' '.join(str(gainsets.read(name).get('description', '')).split())
        out += [f'- `{name}`: {desc}']
    out += ['']
    out += ['## The default comparison', '']
    for profile in ctx['profiles']:
        rows = [(t, k) for k in MAIN_CASES for t in registry.TRAJECTORIES]
        ctls = [c.name for c in registry.BUILTIN_CONTROLLERS]
        worst, holds, n, diverged = 0.0, 0, 0, 0
        for t, k in rows:
            row = {c: res.get(('main', profile, c, t, k), {}) for c in ctls}
            diverged += sum('diverged' in v for v in row.values())
            worst = max([worst] + [r for v in row.values() if 'erms' in v
                                   for r in [over_still(v['erms'], ctx['still'][t]['erms'])]
                                   if not math.isnan(r)])
            holds += paper_order_holds(row)
            n += 1
        name = gainsets.default_name(profile)
        out += [f'- **{profile}** (gains `{name}`): worst eRMS / motionless {worst:.2g} '
                f'over {n * len(ctls)} runs, {diverged} diverged; the paper\'s ordering '
                f'(Proposed < BSMCDO < DBC) holds in {holds} of {n} rows'
                + (' (it does not hold in general).' if holds < n else '.')]
    out += ['']
    for profile in ctx['profiles']:
        out += [f'### {profile}, gains `{gainsets.default_name(profile)}`', '',
                main_table(res, profile, ctx['still']),
                f'![{profile}]({_rel(ctx["figures"][profile][0], doc)})', '']
    if ctx['faults']:
        out += ['## Faults: which controller tolerates which fault best', '',
                'Each fault case at its severity 1 (docs/faults.md), vfs and ramp, paired with '
                'its fault-free twin (case1, the same seed): post-fault eRMS (t >= onset, mm) '
                'and, in brackets, its ratio to the twin\'s on the same window.', '']
        for profile in ctx['profiles']:
            text, best = fault_table(res, profile)
            out += [f'### {profile}', '', text,
                    f'![{profile} faults]({_rel(ctx["figures"][profile][1], doc)})', '']
            counts: dict[str, int] = {}
            for least, *_ in best.values():
                counts[least] = counts.get(least, 0) + 1
            if counts:
                out += ['Least degraded: ' + ', '.join(
                    f'{registry.label(c)} in {v} of {len(best)}' for c, v in
                    sorted(counts.items(), key=lambda x: -x[1])) + ' (case x trajectory).', '']
    if 'ideal' in ctx['profiles']:
        sets = {'ideal, Section 4.1 gains (printed)': {
            key[2:]: v for key, v in res.items() if key[0] == 'printed'}}
        for profile in ctx['profiles']:
            sets[f'{profile}, {gainsets.default_name(profile)} gains'] = {
                key[2:]: v for key, v in res.items() if key[:2] == ('main', profile)}
        out += ['## Against the paper\'s Tables 2-3', '',
                f'Set "ideal, Section 4.1 gains (printed)". {gainsets.PRINTED_NOTE} '
                'Improvements as the paper computes them, (proposed - baseline) / baseline; '
                'the text\'s claims stand beside the metric each one claims (eRMS -73.9 % / '
                '-48.4 %, ea -79.8 % / -60.8 %, none for emax). Table 2 swaps the ramp and vfs '
                'labels relative to the text (which quotes 0.0351 for the sine); several of '
                'its rows have ea > eRMS, impossible for ea = mean |e| (paper-notes).', '']
        for metric, label in (('erms', 'eRMS'), ('ea', 'ea'), ('emax', 'emax')):
            out += [f'### {label}', '', paper_tables.side_by_side(
                sets, metric, {t: ctx['still'][t] for t in registry.PAPER_TRAJECTORIES})]
    if ctx['ablation']:
        text, verdict = ctx['ablation']
        out += [f'## Actor-critic ablation ({ctx["ablation_profile"]} profile)', '',
                f'The proposed controller with its default set, the actor-critic term on and '
                f'off, noise seeds {ctx["seeds"]} (mean eRMS in mm, spread = max - min over the '
                f'seeds). **Result: {verdict}.**', '', text]
    out += ['## Tolerance curves', '']
    tol = ctx['tolerance']
    if tol is None:
        out += ['Not part of this build yet: `eha tolerance` (issue 19 item 4) is not on this '
                'branch. `eha report` calls it through its hook (commands/report.py '
                '`tolerance`) once it is, and puts its curves and margins here.', '']
    else:
        mds, pngs = tol
        out += most_tolerant(Path(mds[0]).with_suffix('.json')) if mds else []
        for md in mds:
            body = [ln for ln in Path(md).read_text().strip().splitlines()
                    if not ln.startswith('![')]      # its figures: linked below, from here
            out += [f'From `{_rel(md, doc)}`:', '', *body, '']
        out += [f'![{Path(p).stem}]({_rel(p, doc)})' for p in pngs] + ['']
    return '\n'.join(out) + '\n' + _kept(doc)


def most_tolerant(path: str | Path) -> list[str]:
    """Markdown lines naming, per fault type and trajectory of ``eha tolerance``'s JSON, the
    controller with the largest tolerance margin (a margin beyond the grid counts as the
    largest), and the margins of the others beside it."""
    p = Path(path)
    if not p.is_file():
        return []
    curves = json.loads(p.read_text())['curves']
    groups: dict[tuple[str, str], list[tuple[float, str]]] = {}
    for key, c in curves.items():
        ftype, ctl, traj = key.split('|')
        m = c.get('margin_magnitude')
        groups.setdefault((ftype, traj), []).append((math.inf if m is None else m, ctl))
    lines = ['Which controller tolerates which fault best (the largest tolerance margin, the '
             'fault magnitude at which its median degradation passes 2x; "> grid": never '
             'within the severities swept):', '']
    for (ftype, traj), rows in groups.items():
        rows.sort(reverse=True)
        fmt = [f'{registry.label(c)} {"> grid" if math.isinf(m) else f"{m:.3g}"}'
               for m, c in rows]
        lines.append(f'- **{ftype}** ({traj}): {registry.label(rows[0][1])} best '
                     f'({", ".join(fmt)}).')
    return lines + ['']


# --- the command ----------------------------------------------------------------------------

def run(args: argparse.Namespace) -> int:
    check_duration(args.duration)
    if args.workers < 1:
        raise UsageError('--workers must be >= 1')
    bad = sorted(set([args.seed, *args.seeds]) & RESERVED_SEEDS)
    if bad:
        raise UsageError(f'seeds {bad} are training seeds (tune.RESERVED_SEEDS): evaluation '
                         'needs others')
    for s in [args.seed, *args.seeds]:
        if not 0 <= s <= 2 ** 31 - 1:
            raise UsageError(f'seeds must be in 0..2^31-1, got {s}')
    out, doc = Path(args.out), Path(args.doc)
    if out.exists() and not out.is_dir():
        raise UsageError(f'--out {out}: exists and is not a directory')
    out.mkdir(parents=True, exist_ok=True)
    t0 = time.monotonic()
    jobs = plan(args.profiles, args.duration, args.seed, args.seeds, not args.no_faults,
                not args.no_ablation)
    print(f'eha report: {len(jobs)} runs, {args.workers} workers', file=sys.stderr)
    results = _map(jobs, args.workers)
    still = {t: motionless(t, args.duration) for t in registry.TRAJECTORIES}
    figures = {}
    for profile in args.profiles:
        paths = (out / f'erms_{profile}.png', out / f'faults_{profile}.png')
        figure_main(results, profile, still, paths[0])
        if not args.no_faults:
            figure_faults(results, profile, paths[1])
        figures[profile] = paths
        (out / f'tables_{profile}.md').write_text(main_table(results, profile, still)
                                                  + ('\n' + fault_table(results, profile)[0]
                                                     if not args.no_faults else ''))
    abl_profile = ablation_profile(args.profiles)
    ablation = None if args.no_ablation else ablation_summary(results, abl_profile, args.seeds)
    tol = None if args.no_tolerance else tolerance(out / 'tolerance',
                                                   lambda s: print(s, file=sys.stderr))
    wall = time.monotonic() - t0
    argv = ' '.join(sys.argv[1:]) if sys.argv and sys.argv[0].endswith(('eha', 'cli.py')) \
        else None
    ctx = {'results': results, 'still': still, 'profiles': args.profiles, 'doc': doc,
           'figures': figures, 'faults': not args.no_faults, 'ablation': ablation,
           'ablation_profile': abl_profile, 'seeds': args.seeds, 'seed': args.seed,
           'tolerance': tol, 'runs': len(jobs), 'wall': wall, 'workers': args.workers,
           'duration': args.duration or 30.0,
           'date': time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime()), 'commit': _commit(),
           'command': f'eha {argv}' if argv else f'eha report --out {args.out}'}
    doc.parent.mkdir(parents=True, exist_ok=True)
    doc.write_text(document(ctx))
    (out / 'report.json').write_text(json.dumps({
        'profiles': args.profiles, 'seed': args.seed, 'seeds': args.seeds,
        'motionless': still, 'wall_s': wall,
        'ablation_verdict': ablation[1] if ablation else None,
        'results': {'|'.join(map(str, k)): v for k, v in sorted(results.items(),
                                                                 key=lambda kv: str(kv[0]))}},
        indent=1))
    print(f'eha report: wrote {doc} and {out}/ ({len(jobs)} runs, {wall:.0f} s)',
          file=sys.stderr)
    return 0
