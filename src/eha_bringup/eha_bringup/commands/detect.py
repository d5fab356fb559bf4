"""The fault monitor's thresholds from fault-free calibration runs, validated on held-out runs.

eha detect [--profile P] [--calibrate [--calibrate-only] [--from-levels]] [--cal-runs N]
           [--runs N] [--fault-runs M] [--fallback-runs K] [--fault-duration S]
           [--gains NAME|FILE] [--workers W] [--curves FILE] [--out DIR] [--docs]

``--calibrate``: run the profile's calibration (fault-free case1 runs, the calibration
controllers x detection.CAL_TRAJECTORIES[profile], seeds 0 .. N-1; eha_bringup.detection)
and write its thresholds (pooled and per controller), quantile, margin and seeds to
config/monitor.yaml, which the profile then applies to every run (``--from-levels``: the
same record from the stored trip levels, no run). Then (always) the
validation on held-out seeds 100000 + i, disjoint from the calibration seeds: the false-alarm
rate of N fault-free 30 s runs (controllers and trajectories in turn), and for every fault
case M held-out runs spread over the severities of its tolerance grid
(eha_bringup.tolerance.SEVERITIES), the controllers and the trajectories, each with its
fault-free twin (same seed, severity 0): detection probability, isolation accuracy, delay
median / p95, degradation; which grid points matter (some controller's median degradation
>= 1.2) on the tolerance curves of eha tolerance where they hold the point (``--curves``, or
the profile's under docs/), else on these runs; a threshold-quantile vs false-alarm vs
detection table. ``ideal`` is deterministic (the seed changes nothing): one run per
controller x trajectory (x severity) instead. ``--out`` writes detect.md and
detect.json; ``--docs`` also puts detect.md into docs/faults.md (between its markers).
"""

import argparse
import csv
import json
import math
import os
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import yaml
from eha_observers.monitor_rows import calibrated_rows

from eha_bringup import batch, system, tolerance
from eha_bringup import detection as D
from eha_bringup.commands import UsageError
from eha_bringup.commands.detect_table import markdown, put_in_docs
from eha_bringup.commands.options import load_gains
from eha_bringup.engine import prepare
from eha_bringup.jit_engine import unsupported
from eha_bringup.scenarios import get_scenario
from eha_common import registry, yaml_doc


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument('--profile', default='ideal', choices=system.PROFILES)
    p.add_argument('--calibrate', action='store_true',
                   help='recalibrate the thresholds first and write config/monitor.yaml')
    p.add_argument('--calibrate-only', action='store_true',
                   help='with --calibrate: no validation')
    p.add_argument('--from-levels', action='store_true',
                   help='with --calibrate: recompute the thresholds from the stored trip '
                        'levels (config/monitor_levels_<profile>.csv) without a run')
    p.add_argument('--cal-runs', type=int, default=None,
                   help='calibration seeds (default: 1 ideal (deterministic), 12 realistic)')
    p.add_argument('--runs', type=int, default=200, help='held-out fault-free runs')
    p.add_argument('--fault-runs', type=int, default=200,
                   help='held-out runs per fault case, spread over its severity grid')
    p.add_argument('--fallback-runs', type=int, default=3,
                   help='the same for fault types the jitted kernel does not cover yet')
    p.add_argument('--fault-duration', type=float, default=14.0,
                   help='seconds of a fault run (onset 10 s; default 14)')
    p.add_argument('--gains', default='tuned', metavar='NAME|FILE',
                   help='gain set (default tuned: the default gains lose tracking in '
                        'realistic draws)')
    batch.add_arguments(p)
    p.add_argument('--curves', default=None, metavar='FILE',
                   help='tolerance.json of eha tolerance that decides which faults matter '
                        '(default: the one under docs/ for the profile; none: the '
                        'validation\'s own runs decide)')
    p.add_argument('--out', default=None, metavar='DIR')
    p.add_argument('--docs', action='store_true',
                   help='write the table into docs/faults.md')


def _source_config() -> Path:
    root = os.environ.get('EHA_ROOT')
    if root and (Path(root) / 'src/eha_bringup/config').is_dir():
        return Path(root) / 'src/eha_bringup/config'
    return system.config_dir()


def write_calibration(profile: str, record: Mapping[str, Any],
                      path: str | Path | None = None) -> Path:
    path = Path(path) if path else _source_config() / 'monitor.yaml'
    data = yaml_doc.read(path) if path.is_file() else {}
    data = data or {}
    data[profile] = record
    path.write_text('# The fault monitor\'s thresholds per profile, from fault-free '
                    'calibration runs:\n# written by `eha detect --calibrate --profile P` '
                    '(docs/faults.md section 3).\n' + yaml.safe_dump(data, sort_keys=False))
    return path


def levels_file(profile: str) -> Path:
    """The calibration's trip levels, one row per run (the record of config/monitor.yaml is
    reproducible from them and them from their seeds: test/core/test_detection.py)."""
    return _source_config() / f'monitor_levels_{profile}.csv'


def write_levels(profile: str, table: Sequence[Mapping[str, Any]]) -> None:
    with open(levels_file(profile), 'w', newline='') as f:
        w = csv.DictWriter(f, fieldnames=list(table[0]))
        w.writeheader()
        for row in table:
            w.writerow({k: (repr(v) if isinstance(v, float) else v) for k, v in row.items()})


def read_levels(profile: str) -> list[dict[str, Any]]:
    with open(levels_file(profile), newline='') as f:
        return list(csv.DictReader(f))


#: where eha report / eha tolerance keep their curves (docs/results/tolerance: eha report's
#: realistic run, docs/tolerance: the ideal one); the profile is read from each file's meta
CURVE_FILES = ('docs/results/tolerance/tolerance.json', 'docs/tolerance/tolerance.json')
#: the degradation from which a fault matters (issue 20)
MATTERS = 1.2


def find_curves(profile: str,
                path: str | None = None) -> tuple[str | None, dict[str, Any] | None]:
    """(name, tolerance.json data) of ``profile``'s tolerance curves: ``path`` or the first
    of CURVE_FILES (under EHA_ROOT) whose meta names the profile; (None, None) if none."""
    root = Path(os.environ.get('EHA_ROOT', '.'))
    for name in ([path] if path else CURVE_FILES):
        cand = Path(name) if path else root / name
        if cand.is_file():
            data = json.loads(cand.read_text())
            if data.get('meta', {}).get('profile') == profile:
                return str(name), data
    return None, None


def curve_degradation(curves: Mapping[str, Any], ftype: str,
                      severity: float) -> dict[str, float] | None:
    """{controller: median degradation} of the tolerance curves at a grid point (every
    trajectory of the curves; None: the curves lack the type or the severity)."""
    out: dict[str, float] = {}
    for key, c in curves['curves'].items():
        typ, controller, trajectory = key.split('|')
        if typ != ftype:
            continue
        for i, s in enumerate(c['severity']):
            if math.isclose(s, severity, rel_tol=1e-9):
                med = c['median'][i]
                med = math.inf if med is None or not math.isfinite(med) else float(med)
                out[controller] = max(out.get(controller, 0.0), med)
    return out or None


def _cycle(i: int, controllers: Sequence[str], trajectories: Sequence[str]) -> tuple[str, str]:
    return controllers[i % len(controllers)], trajectories[(i // len(controllers))
                                                           % len(trajectories)]


def _pct(x: Sequence[float], q: float) -> float:
    return float(np.percentile(x, q)) if len(x) else math.nan


def _deterministic(profile: str) -> bool:
    """Whether a profile's runs do not depend on the seed (ideal: no noise, no draws)."""
    return profile == 'ideal'


def validate(profile: str, record: Mapping[str, Any], runs: int, fault_runs: int,
             fallback_runs: int, fault_duration: float, gains: str | None, workers: int,
             controllers: Sequence[str] | None = None,
             trajectories: Sequence[str] | None = None,
             curves: Mapping[str, Any] | None = None,
             curves_path: str | None = None) -> dict[str, Any]:
    """The validation's results (a JSON-able dict; see the module docstring). ``curves``
    (tolerance.json data, from ``curves_path``) decide which grid points matter where they
    hold the point; the validation's own runs (median degradation against the twins)
    elsewhere."""
    controllers = list(controllers or D.CAL_CONTROLLERS)
    trajectories = list(trajectories or registry.TRAJECTORIES)
    sets = {'applied': calibrated_rows(record['thresholds'], record.get('by_controller', {})),
            **record.get('roc', {})}
    det = _deterministic(profile)
    combos = [(c, tr) for tr in trajectories for c in controllers]
    if det:      # one distinct run per controller x trajectory (x severity)
        runs = len(combos)
    seeds = D.held_out_seeds(max(runs, fault_runs))
    jobs: list[Any] = []
    for i in range(runs):
        c, tr = _cycle(i, controllers, trajectories)
        jobs.append((c, tr, 'case1', 1.0, profile, seeds[0 if det else i], None, None, sets,
                     gains))
    points: list[tuple[str, float]] = []
    twin_keys: dict[tuple[str, str, int], None] = {}
    for label, ftype, plant, severities in D.FAULT_CASES:
        case = D.case_of(ftype)
        _n, _ts, values = prepare('proposed', get_scenario('vfs', case),
                                  sections=({'plant': plant},))
        grid = D.severity_grid(ftype, severities)
        m = fault_runs if unsupported('proposed', values) is None else fallback_runs
        if det:
            m = len(grid) * len(combos)
        for i in range(m):
            if det:
                sev = grid[i // len(combos)]
                c, tr = combos[i % len(combos)]
                seed = seeds[0]
            else:       # seeds spread over the grid points, controllers and trajectories
                sev = grid[i % len(grid)]
                c, tr = _cycle(i // len(grid) + i, controllers, trajectories)
                seed = seeds[i]
            points.append((label, sev))
            twin_keys[(c, tr, seed)] = None
            jobs.append((c, tr, case, sev, profile, seed, fault_duration, plant, sets, gains))
    for c, tr, seed in twin_keys:
        jobs.append((c, tr, 'case1', 0.0, profile, seed, fault_duration, None, sets, gains))
    results = D.run_jobs(jobs, workers)
    free = results[:runs]
    by_point: dict[tuple[str, float], list[dict[str, Any]]] = {}
    for key, r in zip(points, results[runs:runs + len(points)], strict=True):
        by_point.setdefault(key, []).append(r)
    twins = {(r['job'][0], r['job'][1], r['job'][5]): r
             for r in results[runs + len(points):]}
    out = {'profile': profile, 'calibration': {key: record[key] for key in (
        'quantile', 'margin', 'calibration_seeds', 'controllers', 'trajectories', 'runs',
        'gains', 'thresholds', 'by_controller', 'floors') if key in record},
        'deterministic': det,
        'held_out_seeds': [seeds[0], seeds[0 if det else runs - 1]],
        'fault_seeds': [seeds[0], seeds[0 if det else fault_runs - 1]],
        'controllers': controllers, 'trajectories': trajectories,
        'fault_duration': fault_duration, 'gains': gains or 'default',
        'curves': None if curves is None else {
            'path': str(curves_path), **{k: curves['meta'].get(k) for k in (
                'profile', 'runs_per_point', 'controllers', 'trajectories', 'gains')}}}
    # false alarms (any alarm in a fault-free 30 s run)
    ok = [r for r in free if 'diverged' not in r]
    fa = {}
    for label in sets:
        alarms = [r for r in ok if r['alarms'][label][0] is not None]
        fa[label] = {'runs': len(ok), 'alarms': len(alarms),
                     'rate': len(alarms) / len(ok) if ok else math.nan,
                     'by_check': {n: sum(1 for r in alarms
                                         if D.CHECKS[r['alarms'][label][0]] == n)
                                  for n in D.CHECKS},
                     'by_trajectory': {tr: sum(1 for r in alarms if r['job'][1] == tr)
                                       for tr in trajectories}}
    out['false_alarms'] = fa
    out['lost_tracking'] = [list(r['job']) for r in free if 'diverged' in r]
    # faults
    rows: list[dict[str, Any]] = []
    for (label, sev), rs in by_point.items():
        want = D.check_of(label)
        good = [r for r in rs if 'diverged' not in r]
        row: dict[str, Any] = {'fault': label, 'severity': sev, 'runs': len(good),
               'magnitude': _magnitude(label, sev),
               'lost_tracking': len(rs) - len(good), 'by_set': {}}
        degr: dict[str, list[float]] = {}
        for r in good:
            twin = twins.get((r['job'][0], r['job'][1], r['job'][5]))
            if twin and 'erms_after' in twin:
                degr.setdefault(r['job'][0], []).append(r['erms_after'] / twin['erms_after'])
        row['degradation'] = {c: float(np.median(v)) for c, v in degr.items()}
        # the curves scale the type's own case (a stuck encoder is not on them)
        on_type = next((f for lab, f, _p, s in D.FAULT_CASES if lab == label and s is None),
                       None)
        on_curve = curve_degradation(curves, on_type, sev) if curves and on_type else None
        if on_curve is not None:
            row['curve_degradation'] = on_curve
            row['matters'] = any(v >= MATTERS for v in on_curve.values())
            row['decided_by'] = 'curves'
        else:
            row['matters'] = any(v >= MATTERS for v in row['degradation'].values()) or (
                len(rs) > len(good))
            row['decided_by'] = 'runs'
        for lab in sets:
            row['by_set'][lab] = _score_runs(good, lab, want)
        # the runs the applied thresholds miss or misname: (controller, trajectory, seed,
        # named or None, alarm time or None), to find the causes run by run
        row['misses'] = [[r['job'][0], r['job'][1], r['job'][5],
                          None if r['alarms']['applied'][0] is None
                          else D.CHECKS[r['alarms']['applied'][0]], r['alarms']['applied'][1]]
                         for r in good if r['alarms']['applied'][0] is None
                         or D.CHECKS[r['alarms']['applied'][0]] != want]
        rows.append(row)
    out['faults'] = rows
    out['summary'] = _summary(rows, by_point, sets)
    return out


def _magnitude(label: str, sev: float) -> float:
    ftype = next(f for lab, f, _p, _s in D.FAULT_CASES if lab == label)
    return float(tolerance.magnitude(ftype, sev))


def _score_runs(good: Sequence[Mapping[str, Any]], lab: str, want: str) -> dict[str, Any]:
    """Detection, isolation, delays of fault runs ``good`` under threshold set ``lab``."""
    det, iso, early = 0, 0, 0
    delays: list[float] = []
    named: dict[str, int] = {}
    for r in good:
        first, t_a = r['alarms'][lab]
        if first is None:
            continue
        if t_a < r['onset']:
            early += 1
            continue
        det += 1
        delays.append(t_a - r['onset'])
        iso += D.CHECKS[first] == want
        named[D.CHECKS[first]] = named.get(D.CHECKS[first], 0) + 1
    n = max(len(good), 1)
    return {'detected': det / n, 'isolated': iso / n, 'false_before_onset': early / n,
            'named': named, 'n': len(good), 'n_isolated': iso,
            'delay_median': _pct(delays, 50), 'delay_p95': _pct(delays, 95)}


def _summary(rows: Sequence[Mapping[str, Any]],
             by_point: Mapping[tuple[str, float], Sequence[Mapping[str, Any]]],
             sets: Mapping[str, Any]) -> dict[str, Any]:
    """Per fault label: the runs at the grid points that matter, pooled (detected and
    correctly isolated, delay median / p95), and the smallest magnitude that matters."""
    out = {}
    for label, _f, _p, _s in D.FAULT_CASES:
        mine = [r for r in rows if r['fault'] == label]
        if not mine:
            continue
        matter = [r for r in mine if r['matters']]
        runs = [x for r in matter for x in by_point[(label, r['severity'])]
                if 'diverged' not in x]
        out[label] = {'points': len(mine), 'points_that_matter': len(matter),
                      'smallest_that_matters': min((r['magnitude'] for r in matter),
                                                   default=None),
                      'by_set': {lab: _score_runs(runs, lab, D.check_of(label))
                                 for lab in sets}}
    return out


def run(args: argparse.Namespace) -> int:
    for name in ('runs', 'fault_runs', 'fallback_runs', 'workers'):
        if getattr(args, name) < (1 if name in ('runs', 'workers') else 0):
            raise UsageError(f'--{name.replace("_", "-")} is too small')
    if args.gains:
        for c in registry.controller_names():
            load_gains(args.gains, c)
    if args.calibrate and args.from_levels:
        old = system.monitor_calibration(args.profile, _source_config() / 'monitor.yaml')
        if not old:
            raise UsageError(f'profile {args.profile} has no calibration to recompute')
        record = D.record_from_table(args.profile, read_levels(args.profile), old)
        path = write_calibration(args.profile, record)
        print(f'recomputed {args.profile} from its {record["runs"]} stored trip levels '
              f'({levels_file(args.profile).name}): wrote {path}')
    elif args.calibrate:
        _thr, record, table = D.calibrate(args.profile, args.cal_runs, workers=args.workers)
        path = write_calibration(args.profile, record)
        write_levels(args.profile, table)
        print(f'calibrated {args.profile} on {record["runs"]} runs: wrote {path}')
    if args.calibrate:
        for row, value in record['thresholds'].items():
            print(f'  {row} = {value:.3g}')
        if args.calibrate_only:
            return 0
    stored = system.monitor_calibration(args.profile, _source_config() / 'monitor.yaml')
    if not stored:
        raise UsageError(f'profile {args.profile} has no calibration in config/monitor.yaml '
                         '(run eha detect --calibrate)')
    record = stored
    curves_path, curves = find_curves(args.profile, args.curves)
    if args.curves and curves is None:
        raise UsageError(f'{args.curves}: no tolerance curves of profile {args.profile}')
    res = validate(args.profile, record, args.runs, args.fault_runs, args.fallback_runs,
                   args.fault_duration, args.gains, args.workers, curves=curves,
                   curves_path=curves_path)
    res['calibration_command'] = (
        f'eha detect --calibrate --calibrate-only --profile {args.profile} --cal-runs '
        f'{record["calibration_seeds"][1] - record["calibration_seeds"][0] + 1}')
    res['command'] = (f'eha detect --profile {args.profile} --runs {args.runs} --fault-runs '
                      f'{args.fault_runs} --fallback-runs {args.fallback_runs} --fault-duration '
                      f'{args.fault_duration:g} --gains {args.gains}')
    text = markdown(res)
    print(text)
    if args.out:
        out = Path(args.out)
        out.mkdir(parents=True, exist_ok=True)
        (out / 'detect.md').write_text(text)
        (out / 'detect.json').write_text(json.dumps(res, indent=1))
        print(f'wrote {out}/detect.md, detect.json')
    if args.docs:
        print(f'wrote {put_in_docs(args.profile, text)}')
    return 0
