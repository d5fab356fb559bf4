"""Run scenarios in-process with the numerical core and print the tracking metrics (mm).

eha sim --controller proposed --trajectory vfs --case case1 [--duration S] [--json]
        [--set NAME=VALUE ...]
eha sim --table    all controllers x trajectories x cases, markdown like the paper's Tables 2-3,
                   the held-out trajectories beside vfs/ramp and a motionless piston's error
eha sim ... --profile realistic [--seed S]   sensing, servo valve and model mismatch
eha sim ... --profile bench                  realistic + a physical test bench (docs/bench.md)
eha sim ... --compute-delay                  one period of computation delay (any profile)
eha sim ... --gains NAME|FILE                a gain set (tuned, printed) or gain file; without
                                             it the set tuned for the profile
eha sim --vs-paper   the paper's Tables 2-3 next to ours for the sets ideal (Section 4.1
                     gains) and each profile's default set, with the relative improvements
                     computed as the paper does (docs/comparison.md)
"""

import argparse
import json
from collections.abc import Callable, Iterable, Sequence
from typing import Any

import numpy as np
from eha_analysis.metrics import Stats, Windows, tracking_metrics
from eha_analysis.paired import rows as paired_rows
from eha_controller.gains import ControllerGains

from eha_analysis import paper_tables
from eha_bringup import batch, gainsets, jit_engine, system
from eha_bringup.commands import UsageError, options
from eha_bringup.scenarios import get_scenario
from eha_bringup.twin import detection, onset, run_with_twin
from eha_common import registry

#: no interpreter teardown at exit (cli.exit_without_teardown: 0.06-0.08 s of each run): the
#: command writes nothing but its output (the caches it fills are written closed)
TEARDOWN = False
#: the gains of a run: a set of gains, or controller -> gains (:class:`GainsOf`)
Gains = ControllerGains | Callable[[str], ControllerGains]
#: one run of :func:`_run_one`: (controller, trajectory, case, gains, duration[, sections[,
#: fault severity]])
Job = tuple[Any, ...]
#: {(controller, trajectory, case): the run's tracking metrics}
Results = dict[tuple[str, str, str], Windows]


def add_arguments(parser: argparse.ArgumentParser) -> None:
    options.add_scenario_arguments(parser)
    parser.add_argument('--duration', type=str, default=None, help='seconds (default 30)')
    parser.add_argument('--json', action='store_true', help='print the metrics as JSON')
    parser.add_argument('--set', action='append', default=[], metavar='NAME=VALUE',
                        help='override a controller gain (repeatable)')
    parser.add_argument('--table', action='store_true',
                        help='run every controller x trajectory x case and print tables')
    batch.add_arguments(parser)
    parser.add_argument('--vs-paper', action='store_true',
                        help="the paper's Tables 2-3 next to ours for every shipped gain set "
                             'and profile (case1, case2; eRMS, ea, emax)')
    options.add_profile_arguments(parser)


def _duration(text: str | None) -> float | None:
    """--duration [s]: a number the plant's duration row accepts (options.check_duration)."""
    if text is None:
        return None
    try:
        d = float(text)
    except ValueError:
        raise UsageError(f'--duration must be a number, got {text!r}') from None
    options.check_duration(d)
    return d


def _run_one(job: Job) -> tuple[tuple[str, str, str], Windows]:
    controller, trajectory, case, gains, duration, *rest = job
    sections = (rest[0],) if rest and rest[0] else ()
    severity = rest[1] if len(rest) > 1 else 1.0
    if callable(gains):
        gains = gains(controller)
    result = jit_engine.run(controller, get_scenario(trajectory, case, severity), gains,
                            duration, sections=sections)
    return job[:3], result.metrics()


def motionless(trajectory: str, duration: float | None = None, ts: float = 1e-3) -> Stats:
    """The tracking metrics (mm, full window) of a piston that never leaves z_d(0) on
    ``trajectory`` over a run of ``duration`` s (default: the scenario's 30 s): the error
    z_d(0) - z_d(t_k) of ``eha_controller.trajectory.motionless_error``, from the reference
    samples the jitted engine uses (``jit_engine.reference``, the same values)."""
    sc = get_scenario(trajectory, 'case1')
    n = sc.steps if duration is None else int(round(float(duration) / ts))
    z_d = jit_engine.reference(trajectory, n, float(ts))[:, 0]
    return tracking_metrics(np.arange(n) * ts, z_d[0] - z_d)['full']


def trajectory_label(trajectory: str) -> str:
    """``trajectory`` with '(held out)' when tuning never sees it."""
    return f'{trajectory} (held out)' if registry.held_out(trajectory) else trajectory


def format_tables(results: Results, window: str = 'full', gains: str | None = None,
                  duration: float | None = None, still: dict[str, Stats] | None = None,
                  cases: Sequence[str] | None = None,
                  trajectories: Sequence[str] | None = None) -> str:
    """Markdown tables like the paper's Tables 2-3 from {(ctrl, traj, case): metrics}: one
    per case, the held-out trajectories beside vfs/ramp, and a last column with a motionless
    piston's error (``still``: {trajectory: metrics}, computed when not given). ``gains``:
    the set's name; the printed set's tables carry its one-line note (gainsets)."""
    controllers = [c for c in registry.controller_names()
                   if any(k[0] == c for k in results)]
    case_list = [k for k in (cases or registry.CASE_NAMES) if any(r[2] == k for r in results)]
    traj_list = [t for t in (trajectories or registry.TRAJECTORIES)
                 if any(r[1] == t for r in results)]
    if still is None:
        still = {t: motionless(t, duration) for t in traj_list}
    lines = []
    if gains is not None:
        lines += [f'Gains: {gainsets.describe(gains)}.' if not gainsets.is_printed(gains)
                  else gainsets.PRINTED_NOTE, '']
    for case in case_list:
        lines.append(f'### {case} (window: {window}, mm)')
        lines.append('')
        lines.append('| Trajectory | Metric | ' + ' | '.join(map(registry.label, controllers))
                     + ' | Motionless |')
        lines.append('|---|---|' + '---|' * (len(controllers) + 1))
        for traj in traj_list:
            for metric, label in (('erms', 'eRMS'), ('ea', 'ea'), ('emax', 'emax')):
                cells = []
                for c in controllers:
                    m = results.get((c, traj, case))
                    cells.append('-' if m is None else f'{m[window][metric]:.4f}')
                ref = still.get(traj)
                cells.append('-' if ref is None or window != 'full' else f'{ref[metric]:.4f}')
                lines.append(f'| {trajectory_label(traj)} | {label} | ' + ' | '.join(cells)
                             + ' |')
        lines.append('')
    return '\n'.join(lines)


class GainsOf:
    """Picklable controller -> ControllerGains (a gain file plus --set)."""

    def __init__(self, gains_file: str | None, pairs: Iterable[str] = ()) -> None:
        self.gains_file, self.pairs = gains_file, tuple(pairs)

    def __call__(self, controller: str) -> ControllerGains:
        return options.load_gains(self.gains_file, controller, self.pairs)


def run_table(gains: Gains, duration: float | None, workers: int = 2,
              sections: dict[str, Any] | None = None, cases: Sequence[str] | None = None,
              trajectories: Sequence[str] | None = None,
              controllers: Sequence[str] | None = None) -> Results:
    """{(controller, trajectory, case): metrics} of every combination (default: all)."""
    jobs = [(c, t, k, gains, duration, sections) for k in (cases or registry.CASE_NAMES)
            for t in (trajectories or registry.TRAJECTORIES)
            for c in (controllers or registry.controller_names())]
    return dict(batch.map_runs(_run_one, jobs, workers, chunksize=None))


def paper_sets(seed: int = 0,
               profiles: Sequence[str] | None = None) -> list[tuple[str, str, str]]:
    """[(name, gain set, profile)] of ``--vs-paper``: the Section 4.1 set (ideal), then each
    profile's default set (gainsets.default_name)."""
    sets = [('ideal, Section 4.1 gains', 'printed', 'ideal')]
    for profile in (profiles or system.PROFILES):
        name = gainsets.default_name(profile)
        if gainsets.path_of(name).is_file():
            sets.append((f'{profile}, {name} gains', name, profile))
    return sets


def vs_paper(duration: float | None, workers: int,
             seed: int = 0) -> tuple[str, dict[str, dict[tuple[str, str, str], Stats]]]:
    """Markdown of the paper's Tables 2-3 next to ours (eha_analysis.paper_tables)."""
    names: list[str] = []
    jobs: list[Job] = []
    for name, gains_file, profile in paper_sets(seed):
        for (k, t) in paper_tables.TABLES:
            for c in paper_tables.CONTROLLERS:
                names.append(name)
                jobs.append((c, t, k, GainsOf(gains_file), duration,
                             options.profile_sections(profile, seed)))
    out = batch.map_runs(_run_one, jobs, workers, chunksize=None)     # one pool for every set
    sets: dict[str, dict[tuple[str, str, str], Stats]] = {name: {} for name in names}
    for name, (key, m) in zip(names, out, strict=True):
        sets[name][key] = m['full']
    still = {t: motionless(t, duration) for t in {t for _, t in paper_tables.TABLES}}
    text = [f'Set "ideal, Section 4.1 gains": {gainsets.PRINTED_NOTE}', '']
    for metric, label in (('erms', 'eRMS'), ('ea', 'ea'), ('emax', 'emax')):
        text += [f'### {label} (mm, 0 to the end; improvements: (proposed - baseline) / '
                 'baseline)', '', paper_tables.side_by_side(sets, metric, still)]
    return '\n'.join(text), sets


def run(args: argparse.Namespace) -> int:
    duration = _duration(args.duration)
    if args.workers < 1:
        raise UsageError('--workers must be >= 1')
    if args.vs_paper:
        text, sets = vs_paper(duration, args.workers, args.seed)
        if args.json:
            print(json.dumps({name: {'|'.join(k): v for k, v in r.items()}
                              for name, r in sets.items()}, indent=1))
        else:
            print(text)
        return 0
    name = options.resolve_gains(args)
    gains = GainsOf(name, args.set)
    for c in registry.controller_names():
        gains(c)            # refuse a bad file or --set before running anything
    sections = options.profile_sections(args.profile, args.seed, args.compute_delay)
    if args.table:
        results = run_table(gains, duration, args.workers, sections)
        if args.json:
            print(json.dumps({'|'.join(k): v for k, v in results.items()}, indent=1))
        else:
            print(f'profile {args.profile}, seed {args.seed}')
            print(format_tables(results, gains=name, duration=duration))
        return 0
    options.fault_severity_rows(args.case, args.fault_severity)  # refuse a bad severity first
    result, paired = run_with_twin(args.controller, args.trajectory, args.case,
                                   args.fault_severity, gains(args.controller), duration,
                                   (sections,) if sections else ())
    metrics = result.metrics()
    found = detection(result, onset(args.case))
    if args.json:
        print(json.dumps({'controller': args.controller, 'trajectory': args.trajectory,
                          'case': args.case, 'fault_severity': args.fault_severity,
                          'profile': args.profile, 'gains': gainsets.describe(name),
                          'metrics': metrics, 'paired': paired, 'detection': found,
                          'motionless': motionless(args.trajectory, duration)}, indent=1))
    else:
        print(f'{registry.label(args.controller)} {args.trajectory} {args.case} (mm; '
              f'profile {args.profile}, gains {gainsets.describe(name)})')
        for window, m in metrics.items():
            print(f'  {window:10s} eRMS {m["erms"]:.4f}  ea {m["ea"]:.4f}  emax {m["emax"]:.4f}')
        if paired is not None:
            print(f'  against the fault-free twin (severity 0), from t = {paired["t_onset"]:g} s:')
            for q, v in paired_rows(paired):
                print(f'    {q}: {v if isinstance(v, str) else f"{v:.4g}"}')
        if found is not None:
            print(f'  fault monitor: alarm [s] {_opt(found["t_alarm"])}, detection delay '
                  f'[s] {_opt(found["detection_delay"])}, isolated {found["isolated"] or "-"}')
        still = motionless(args.trajectory, duration)
        print(f'  motionless eRMS {still["erms"]:.4f}  ea {still["ea"]:.4f}  emax '
              f'{still["emax"]:.4f} (full window)')
        if gainsets.is_printed(name):
            print(gainsets.PRINTED_NOTE)
    return 0


def _opt(x: float | None) -> str:
    return '-' if x is None else f'{x:.3f}'
