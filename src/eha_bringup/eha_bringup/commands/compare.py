"""Run every controller x trajectory x case through the ROS 2 nodes and report.

Each run goes through the real nodes in lockstep (bringup.run_scenario), recorded to a bag
under OUT/bags; then every bag is scored and OUT gets report.md (summary, tables, figures),
table.csv, scores.csv/json and figures/. --bags builds the report from existing bags instead.

--faults TYPE... runs controllers x trajectories x fault types instead of the cases: each run
is case1 (disturbances) with the fault scheduled at --fault-t0 (the plant row
``faults.<type>.t0``, ``fault.t0`` for leakage; --set changes its parameters), and OUT also
gets faults.md / faults.csv (detection delay, false alarms, cf_hat error, tracking before
and after: eha_analysis.faults; no twin is recorded yet, so the paired degradation and
recovery read "-": eha sim and eha score --twin give them) and figures/faults/*.png (onset
and alarm marked).
"""

import argparse
import multiprocessing
import os
import signal
import sys
import time
from collections.abc import Sequence
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

from eha_analysis.bag import BagError
from eha_analysis.report import write_fault_report, write_report
from eha_analysis.runs import Run
from eha_analysis.scoring import score_bag

from eha_bringup import gainsets
from eha_bringup.batch import progress_bar
from eha_bringup.bringup import bags_dir_problem, run_scenario
from eha_bringup.commands import UsageError
from eha_bringup.commands.options import add_profile_arguments, check_duration, resolve_gains
from eha_bringup.commands.run import add_system_arguments, parse_overrides, with_profile
from eha_bringup.commands.score import load_scores
from eha_common import registry

#: one run of :func:`_one`: (i, n, name, controller, trajectory, case, mode, layout, sched,
#: duration, bags dir, overrides, progress)
Job = tuple[int, int, str, str, str, str, str, str, str, float | None, str,
            dict[str, Any] | None, bool]
#: what :func:`_one` returns: (name, [(run name, message)], score, run) (None: no score)
Outcome = tuple[str, list[tuple[str, str]], dict[str, Any] | None, Any]


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument('--out', metavar='DIR',
                        help='report directory (default: reports/compare_<time>)')
    parser.add_argument('--duration', type=float, metavar='S',
                        help='simulated seconds per run (default: the scenario\'s, 30 s)')
    names = registry.controller_names()
    parser.add_argument('--controllers', nargs='+', default=list(names), choices=names,
                        metavar='C', help=f'default: all ({", ".join(names)})')
    parser.add_argument('--trajectories', nargs='+', default=list(registry.PAPER_TRAJECTORIES),
                        choices=registry.TRAJECTORIES, metavar='T',
                        help=f'default: {" ".join(registry.PAPER_TRAJECTORIES)} (the '
                             f'paper\'s; held out of tuning: '
                             f'{" ".join(registry.HELD_OUT_TRAJECTORIES)})')
    parser.add_argument('--cases', nargs='+', default=list(registry.CASE_NAMES),
                        choices=registry.CASE_NAMES, metavar='CASE',
                        help=f'default: {" ".join(registry.CASE_NAMES)}')
    parser.add_argument('--faults', nargs='+', choices=registry.FAULT_NAMES, metavar='TYPE',
                        help='run case1 with each fault type instead of the cases '
                             f'({", ".join(registry.FAULT_NAMES)}; docs/faults.md)')
    parser.add_argument('--fault-t0', type=float, metavar='S',
                        help='fault onset [s] with --faults (default: 10 s, or half the '
                             '--duration when that is shorter than 20 s)')
    parser.add_argument('--set', action='append', default=[], metavar='NAME=VALUE',
                        help='override a node parameter for every run, e.g. '
                             'faults.valve_bias.bias=0.005 (repeatable)')
    add_system_arguments(parser)
    add_profile_arguments(parser)
    parser.add_argument('--jobs', type=int, metavar='N',
                        help='runs at once (default: lockstep two per CPU, real time 1)')
    parser.add_argument('--quiet', action='store_true', help='no progress bar')
    parser.add_argument('--bags', nargs='+', metavar='BAG',
                        help='do not run: build the report from these recorded bags')


def _score_all(paths: Sequence[str], warn: Any) -> list[Run]:
    return load_scores(paths, 'stream', warn)


def fault_after_end(cases: Sequence[str], duration: float | None) -> list[str]:
    """One note per case whose fault is scheduled at or after the end of a ``duration`` run
    (such a run is the same as case1)."""
    if duration is None:
        return []
    notes = []
    for name in cases:
        case = registry.CASES[name]
        if case.fault is not None and case.t0 is not None and case.t0 >= duration:
            notes.append(f'{name}: its fault is scheduled at {case.t0:g} s, at or after the '
                         f'end of these {duration:g} s runs, so {name} runs without a fault '
                         f'(the same as case1).')
    return notes


def fault_onset(t0: float | None, duration: float | None) -> float:
    """The onset of --faults runs: --fault-t0, else 10 s, or half a run shorter than 20 s."""
    if t0 is not None:
        if not (t0 >= 0.0 and t0 < 1e6):
            raise UsageError(f'--fault-t0 must be >= 0, got {t0}')
        if duration is not None and t0 >= duration:
            raise UsageError(f'--fault-t0 {t0:g} is at or after the end of the '
                             f'{duration:g} s runs')
        return float(t0)
    if duration is not None and duration < 20.0:
        return duration / 2.0
    return 10.0


def fault_runs(args: argparse.Namespace) -> list[tuple[str, str, dict[str, Any]]]:
    """[(name, case, overrides)] of the runs: the cases, or case1 x each --faults type."""
    base = parse_overrides(args.set)
    if not args.faults:
        return [(c, c, dict(base)) for c in args.cases]
    t0 = fault_onset(args.fault_t0, args.duration)
    return [(name, 'case1', {**base, registry.FAULT_TYPES[name].param('t0'): t0})
            for name in args.faults]


def run_jobs(args: argparse.Namespace, n_runs: int) -> int:
    """How many runs go at once: --jobs, else (lockstep) two per CPU, at most the runs (a
    run's start-up, shutdown and scoring leave its cores idle part of the time: on 2 cores the
    18 runs took 110 s two at a time, 91 s three, 86 s four); real time: one (runs side by
    side would compete for the cores the periods need)."""
    if args.jobs is not None:
        if args.jobs < 1:
            raise UsageError(f'--jobs must be >= 1, got {args.jobs}')
        return min(args.jobs, max(n_runs, 1))
    if args.mode == 'realtime':
        return 1
    return max(1, min(2 * (os.cpu_count() or 1), n_runs))


def _one(job: Job) -> Outcome:
    """One run and its score, in a worker process: (name, failures, score, data)."""
    i, n, name, ctl, traj, case, mode, layout, sched, duration, bags_dir, overrides, progress = \
        job
    print(f'eha compare: [{i}/{n}] {name}', file=sys.stderr, flush=True)
    try:
        outcome = run_scenario(ctl, traj, case, mode=mode, layout=layout, duration=duration,
                               record=True, bag_name=name, bags_dir=bags_dir,
                               progress=progress, overrides=overrides, sched=sched)
    except (FileExistsError, FileNotFoundError, RuntimeError) as exc:
        return name, [(name, str(exc))], None, None
    if outcome.returncode == 130:
        return name, [(name, 'interrupted')], None, None
    failures: list[tuple[str, str]] = []
    if outcome.returncode != 0:
        failures.append((name, getattr(outcome, 'message', '') or
                         f'exit code {outcome.returncode}'))
    if outcome.bag_path is None or not Path(outcome.bag_path).exists():
        if outcome.returncode == 0:
            failures.append((name, 'no bag recorded'))
        return name, failures, None, None
    try:
        score, data = score_bag(outcome.bag_path)
    except BagError as exc:
        return name, failures + [(name, str(exc))], None, None
    print(f'eha compare: {name}: {outcome.wall_time:.1f} s wall for '
          f'{outcome.sim_time:.2f} s simulated', file=sys.stderr, flush=True)
    return name, failures, score, data


def _ignore_sigint() -> None:
    """A worker between runs ignores SIGINT (the parent ends the pool); run_scenario handles
    it during a run and restores this afterwards."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)


def _run_all(jobs: Sequence[Job], workers: int,
             progress: bool | None = None) -> list[Outcome] | None:
    """The results of ``jobs`` in their order; None if interrupted (SIGINT reaches the
    workers' runs too: each stops its nodes and keeps its bag). Several at a time: a progress
    bar of the runs done and left (batch.progress_bar: off when ``progress`` is false or
    stderr is not a terminal)."""
    if workers <= 1:
        results: list[Outcome] = []
        for job in jobs:
            result = _one(job)
            if result[1] and result[1][-1][1] == 'interrupted':
                return None
            results.append(result)
        return results
    # fork: the workers inherit the imported modules (no second start-up of the venv)
    with ProcessPoolExecutor(workers, mp_context=multiprocessing.get_context('fork'),
                             initializer=_ignore_sigint) as pool:
        try:
            results = []
            with progress_bar(len(jobs), 'runs', progress) as bar:
                for result in pool.map(_one, jobs):
                    results.append(result)
                    bar.update(1)
            return results
        except KeyboardInterrupt:
            pool.shutdown(wait=True, cancel_futures=True)
            return None


def run(args: argparse.Namespace) -> int:
    def warn(text: str) -> None:
        print(f'eha compare: warning: {text}', file=sys.stderr)
    check_duration(args.duration)
    args.gains = resolve_gains(args)
    runs_of = fault_runs(args) if not args.bags else []
    out = Path(args.out or f'reports/compare_{time.strftime("%Y%m%d-%H%M%S")}')
    if args.bags:
        runs = _score_all(args.bags, warn)
        failures: list[tuple[str, str]] = []
        notes = [f'Built from {len(runs)} recorded bags.']
    else:
        if out.exists() and not out.is_dir():
            raise UsageError(f'--out {out}: exists and is not a directory')
        if out.exists() and any(out.iterdir()):
            raise UsageError(f'{out}: exists and is not empty (choose another --out)')
        problem = bags_dir_problem(out / 'bags')
        if problem:
            raise UsageError(f'--out {problem}')
        fault_notes = [] if args.faults else fault_after_end(args.cases, args.duration)
        for text in fault_notes:
            warn(text)
        bags_dir = out / 'bags'
        combos = [(c, t, k) for k in runs_of for t in args.trajectories
                  for c in args.controllers]
        workers = run_jobs(args, len(combos))
        # the progress display of a run only when the runs go one at a time
        jobs = [(i, len(combos), f'{ctl}_{traj}_{label}', ctl, traj, case, args.mode,
                 args.layout, args.sched, args.duration, str(bags_dir),
                 with_profile(overrides, args, ctl) or None, workers <= 1)
                for i, (ctl, traj, (label, case, overrides)) in enumerate(combos, 1)]
        t0 = time.monotonic()
        results = _run_all(jobs, workers, False if args.quiet else None)
        if results is None:
            print('eha compare: interrupted', file=sys.stderr)
            return 130
        runs, failures = [], []
        for _name, run_failures, score, data in results:
            failures += run_failures
            if score is not None:
                for text in score['warnings']:
                    warn(text)
                runs.append((score, data))
        if any(f[1] == 'interrupted' for f in failures):
            print('eha compare: interrupted', file=sys.stderr)
            return 130
        parallel = f', {workers} at a time' if workers > 1 else ''
        notes = [f'{len(combos)} runs ({args.mode}, {args.layout} layout, profile '
                 f'{args.profile}, gains {gainsets.describe(args.gains)}, duration '
                 f'{args.duration if args.duration else "scenario default"} s{parallel}), '
                 f'{time.monotonic() - t0:.0f} s wall time; bags in `bags/`.']
        if gainsets.is_printed(args.gains):
            notes.append(gainsets.PRINTED_NOTE)
        notes += [f'Note: {text}' for text in fault_notes]
    if args.faults:
        notes.append(f'Fault runs: case1 with {", ".join(args.faults)} from t = '
                     f'{fault_onset(args.fault_t0, args.duration):g} s; detection and '
                     f'tracking in faults.md (definitions: docs/faults.md).')
    path = write_report(runs, out, failures=failures, notes=notes)
    print(f'eha compare: report written to {path}', file=sys.stderr)
    if args.faults or any(s.get('faults') for s, _ in runs):
        written = write_fault_report(runs, out)
        print(f'eha compare: fault report written to {written[0]}', file=sys.stderr)
    for name, message in failures:
        print(f'eha compare: failed: {name}: {message.splitlines()[0] if message else ""}',
              file=sys.stderr)
    return 1 if failures else 0
