"""The fault monitor's thresholds from fault-free calibration runs, validated on held-out runs.

eha detect [--profile P] [--calibrate [--calibrate-only]] [--cal-runs N] [--runs N] [--fault-runs M]
           [--fallback-runs K] [--fault-duration S] [--gains NAME|FILE] [--workers W]
           [--out DIR] [--docs]

``--calibrate``: run the profile's calibration (fault-free case1 runs, every controller x vfs,
ramp, seeds 0 .. N-1; eha_bringup.detection) and write its thresholds, quantile, margin and
seeds to config/monitor.yaml, which the profile then applies to every run. Then (always) the
validation on held-out seeds 100000 + i, disjoint from the calibration seeds: the false-alarm
rate of N fault-free 30 s runs (controllers and trajectories in turn), and for every fault
case and severity of detection.SEVERITIES M runs (the jitted engine; a fault type the kernel
does not cover yet runs on the Python engine with K runs) with their fault-free twins
(same seed): detection probability, isolation accuracy, delay median / p95, degradation;
a threshold-quantile vs false-alarm vs detection table. ``--out`` writes detect.md and
detect.json; ``--docs`` also puts detect.md into docs/faults.md (between its markers).
"""

import json
import math
import os
from pathlib import Path

import numpy as np

from eha_bringup.commands import UsageError
from eha_common import registry

ANCHOR = '<!-- eha detect tables -->'
BEGIN = '<!-- eha detect {profile}: begin (generated, do not edit) -->'
END = '<!-- eha detect {profile}: end -->'


def add_arguments(p):
    from eha_bringup.system import PROFILES
    p.add_argument('--profile', default='ideal', choices=PROFILES)
    p.add_argument('--calibrate', action='store_true',
                   help='recalibrate the thresholds first and write config/monitor.yaml')
    p.add_argument('--calibrate-only', action='store_true',
                   help='with --calibrate: no validation')
    p.add_argument('--cal-runs', type=int, default=None,
                   help='calibration seeds (default: 1 ideal (deterministic), 12 realistic)')
    p.add_argument('--runs', type=int, default=200, help='held-out fault-free runs')
    p.add_argument('--fault-runs', type=int, default=30,
                   help='held-out runs per fault case and severity (jitted engine)')
    p.add_argument('--fallback-runs', type=int, default=3,
                   help='the same for fault types the jitted kernel does not cover yet')
    p.add_argument('--fault-duration', type=float, default=14.0,
                   help='seconds of a fault run (onset 10 s; default 14)')
    p.add_argument('--gains', default='tuned', metavar='NAME|FILE',
                   help='gain set (default tuned: the default gains lose tracking in '
                        'realistic draws)')
    from eha_bringup import batch
    batch.add_arguments(p)
    p.add_argument('--out', default=None, metavar='DIR')
    p.add_argument('--docs', action='store_true',
                   help='write the table into docs/faults.md')


def _source_config():
    root = os.environ.get('EHA_ROOT')
    if root and (Path(root) / 'src/eha_bringup/config').is_dir():
        return Path(root) / 'src/eha_bringup/config'
    from eha_bringup import system
    return system.config_dir()


def write_calibration(profile, record, path=None):
    import yaml
    path = Path(path) if path else _source_config() / 'monitor.yaml'
    data = yaml.safe_load(path.read_text()) if path.is_file() else {}
    data = data or {}
    data[profile] = record
    path.write_text('# The fault monitor\'s thresholds per profile, from fault-free '
                    'calibration runs:\n# written by `eha detect --calibrate --profile P` '
                    '(docs/faults.md section 3).\n' + yaml.safe_dump(data, sort_keys=False))
    return path


def levels_file(profile):
    """The calibration's trip levels, one row per run (the record of config/monitor.yaml is
    reproducible from them and them from their seeds: test/core/test_detection.py)."""
    return _source_config() / f'monitor_levels_{profile}.csv'


def write_levels(profile, table):
    import csv
    with open(levels_file(profile), 'w', newline='') as f:
        w = csv.DictWriter(f, fieldnames=list(table[0]))
        w.writeheader()
        for row in table:
            w.writerow({k: (repr(v) if isinstance(v, float) else v) for k, v in row.items()})


def read_levels(profile):
    import csv
    with open(levels_file(profile), newline='') as f:
        return list(csv.DictReader(f))


def _cycle(i, controllers, trajectories):
    return controllers[i % len(controllers)], trajectories[(i // len(controllers))
                                                           % len(trajectories)]


def _pct(x, q):
    return float(np.percentile(x, q)) if len(x) else math.nan


def validate(profile, record, runs, fault_runs, fallback_runs, fault_duration, gains,
             workers, controllers=None, trajectories=None):
    """The validation's results (a JSON-able dict; see the module docstring)."""
    from eha_common.registry import controller_names

    from eha_bringup import detection as D
    from eha_bringup.engine import prepare
    from eha_bringup.jit_engine import unsupported
    from eha_bringup.scenarios import get_scenario
    controllers = list(controllers or controller_names())
    trajectories = list(trajectories or D.CAL_TRAJECTORIES)
    sets = {'applied': record['thresholds'], **record.get('roc', {})}
    seeds = D.held_out_seeds(max(runs, fault_runs))
    jobs = []
    for i in range(runs):
        c, tr = _cycle(i, controllers, trajectories)
        jobs.append((c, tr, 'case1', 1.0, profile, seeds[i], None, None, sets, gains))
    points = []
    for label, case, plant, severities in D.FAULT_CASES:
        _n, _ts, values = prepare('proposed', get_scenario('vfs', case),
                                  sections=({'plant': plant},))
        m = fault_runs if unsupported('proposed', values) is None else fallback_runs
        for sev in D.severity_grid(case, severities):
            points.append((label, case, sev, m))
            for i in range(m):
                c, tr = _cycle(i, controllers, trajectories)
                jobs.append((c, tr, case, sev, profile, seeds[i], fault_duration, plant, sets,
                             gains))
    twins = {}
    n_twin = max([p[3] for p in points] or [0])
    for i in range(n_twin):
        c, tr = _cycle(i, controllers, trajectories)
        jobs.append((c, tr, 'case1', 0.0, profile, seeds[i], fault_duration, None, sets,
                     gains))
    results = D.run_jobs(jobs, workers)
    free = results[:runs]
    by_point = {}
    k = runs
    for label, _case, sev, m in points:
        by_point[(label, sev)] = results[k:k + m]
        k += m
    for r in results[k:]:
        twins[r['job'][5]] = r
    out = {'profile': profile, 'calibration': {key: record[key] for key in (
        'quantile', 'margin', 'calibration_seeds', 'controllers', 'trajectories', 'runs',
        'gains', 'thresholds', 'floors') if key in record},
        'held_out_seeds': [seeds[0], seeds[runs - 1]] if runs else [],
        'fault_seeds': [seeds[0], seeds[max(fault_runs, fallback_runs) - 1]],
        'controllers': controllers, 'trajectories': trajectories,
        'fault_duration': fault_duration, 'gains': gains or 'default'}
    # false alarms (any alarm in a fault-free 30 s run)
    ok = [r for r in free if 'diverged' not in r]
    fa = {}
    for label in sets:
        alarms = [r for r in ok if r['alarms'][label][0] is not None]
        fa[label] = {'runs': len(ok), 'alarms': len(alarms),
                     'rate': len(alarms) / len(ok) if ok else math.nan,
                     'by_check': {n: sum(1 for r in alarms
                                         if D.CHECKS[r['alarms'][label][0]] == n)
                                  for n in D.CHECKS}}
    out['false_alarms'] = fa
    out['lost_tracking'] = [list(r['job']) for r in free if 'diverged' in r]
    # faults
    rows = []
    for (label, sev), rs in by_point.items():
        want = D.check_of(label)
        good = [r for r in rs if 'diverged' not in r]
        row = {'fault': label, 'severity': sev, 'runs': len(good),
               'lost_tracking': len(rs) - len(good), 'by_set': {}}
        degr = {}
        for r in good:
            twin = twins.get(r['job'][5])
            if twin and 'erms_after' in twin and twin['job'][:2] == r['job'][:2]:
                degr.setdefault(r['job'][0], []).append(r['erms_after'] / twin['erms_after'])
        row['degradation'] = {c: float(np.median(v)) for c, v in degr.items()}
        row['matters'] = any(v >= 1.2 for v in row['degradation'].values())
        for lab in sets:
            det, iso, delays, early, named = 0, 0, [], 0, {}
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
            row['by_set'][lab] = {'detected': det / n, 'isolated': iso / n,
                                  'false_before_onset': early / n, 'named': named,
                                  'delay_median': _pct(delays, 50), 'delay_p95': _pct(delays, 95)}
        rows.append(row)
    out['faults'] = rows
    return out


def _f(x, fmt='.3f'):
    return '-' if x is None or (isinstance(x, float) and not math.isfinite(x)) else \
        format(x, fmt)


def markdown(res):
    from eha_bringup import detection as D
    cal = res['calibration']
    lines = [f'#### Profile `{res["profile"]}`', '',
             f'`{res["command"]}`' if res.get('command') else '', '',
             f'Calibration: seeds {cal["calibration_seeds"][0]}..{cal["calibration_seeds"][1]}'
             f' ({cal["runs"]} fault-free case1 runs: {", ".join(cal["controllers"])} x '
             f'{", ".join(cal["trajectories"])} x gains {", ".join(cal["gains"])}), quantile '
             f'{cal["quantile"]:g}, margin {cal["margin"]:g}, floors '
             + ', '.join(f'`{k}` {v:g}' for k, v in cal.get('floors', {}).items())
             + '. Held-out seeds '
             f'{res["held_out_seeds"][0]}..{res["held_out_seeds"][1]} (fault-free, 30 s), '
             f'fault runs on seeds {res["fault_seeds"][0]}..{res["fault_seeds"][1]} '
             f'({res["fault_duration"]:g} s, onset 10 s; controllers and trajectories in '
             f'turn, gains {res["gains"]}), each with its fault-free twin (same seed).', '',
             '| threshold | value |', '|---|---|']
    for name, row, _c in D.STATS:
        lines.append(f'| `{row}` ({name}) | {cal["thresholds"][row]:.3g} |')
    fa = res['false_alarms']['applied']
    lines += ['', f'False alarms: **{fa["alarms"]} of {fa["runs"]}** fault-free held-out runs '
              f'({100 * fa["rate"]:.1f} % per 30 s run; by check: '
              + ', '.join(f'{k} {v}' for k, v in fa['by_check'].items() if v) + ')'
              + (f'; {len(res["lost_tracking"])} runs lost tracking (not counted)'
                 if res['lost_tracking'] else '') + '.', '',
              '| fault | severity | runs | degradation (median per controller) | matters | '
              'detected | isolated | named (runs) | delay median [s] | delay p95 [s] |',
              '|---|---|---|---|---|---|---|---|---|---|']
    for row in res['faults']:
        s = row['by_set']['applied']
        if not row['runs']:
            lines.append(f'| {row["fault"]} | {row["severity"]:g} | 0 | not run (the jitted '
                         'kernel does not cover it yet; --fallback-runs) | - | - | - | - | - '
                         '| - |')
            continue
        deg = ', '.join(f'{c} {v:.2f}' for c, v in sorted(row['degradation'].items()))
        lines.append(f'| {row["fault"]} | {row["severity"]:g} | {row["runs"]} | {deg or "-"} '
                     f'| {"yes" if row["matters"] else "no"} | {100 * s["detected"]:.0f} % | '
                     f'{100 * s["isolated"]:.0f} % | '
                     + (', '.join(f'{k} {v}' for k, v in s['named'].items()) or '-')
                     + f' | {_f(s["delay_median"])} | '
                     f'{_f(s["delay_p95"])} |')
    lines += ['', 'Threshold quantile (margin as above) vs false alarms vs detection (the '
              'same runs; detection = correctly isolated, over the fault points that matter):',
              '', '| thresholds | false alarms | detected + isolated (faults that matter) |',
              '|---|---|---|']
    for lab in res['false_alarms']:
        f = res['false_alarms'][lab]
        mat = [r['by_set'][lab]['isolated'] for r in res['faults'] if r['matters']]
        lines.append(f'| {lab} | {f["alarms"]}/{f["runs"]} ({100 * f["rate"]:.1f} %) | '
                     + (f'{100 * np.mean(mat):.0f} % (min {100 * min(mat):.0f} %)'
                        if mat else '-') + ' |')
    return '\n'.join(lines) + '\n'


def put_in_docs(profile, text, path=None):
    root = os.environ.get('EHA_ROOT', '.')
    path = Path(path) if path else Path(root) / 'docs' / 'faults.md'
    doc = path.read_text()
    b, e = BEGIN.format(profile=profile), END.format(profile=profile)
    block = f'{b}\n{text}{e}'
    if b in doc and e in doc:
        doc = doc[:doc.index(b)] + block + doc[doc.index(e) + len(e):]
    else:
        if ANCHOR not in doc:
            raise UsageError(f'{path} has no "{ANCHOR}" line to put the table after')
        doc = doc.replace(ANCHOR, f'{ANCHOR}\n\n{block}', 1)
    path.write_text(doc)
    return path


def run(args):
    from eha_bringup import detection as D
    from eha_bringup import system
    for name in ('runs', 'fault_runs', 'fallback_runs', 'workers'):
        if getattr(args, name) < (1 if name in ('runs', 'workers') else 0):
            raise UsageError(f'--{name.replace("_", "-")} is too small')
    if args.gains:
        from eha_bringup.commands.sim import load_gains
        for c in registry.controller_names():
            load_gains(args.gains, c)
    if args.calibrate:
        _thr, record, table = D.calibrate(args.profile, args.cal_runs, workers=args.workers)
        record['roc'] = D.roc_sets(D.levels_from_table(table))
        path = write_calibration(args.profile, record)
        write_levels(args.profile, table)
        print(f'calibrated {args.profile} on {record["runs"]} runs: wrote {path}')
        for row, value in record['thresholds'].items():
            print(f'  {row} = {value:.3g}')
        if args.calibrate_only:
            return 0
    record = system.monitor_calibration(args.profile, _source_config() / 'monitor.yaml')
    if not record:
        raise UsageError(f'profile {args.profile} has no calibration in config/monitor.yaml '
                         '(run eha detect --calibrate)')
    res = validate(args.profile, record, args.runs, args.fault_runs, args.fallback_runs,
                   args.fault_duration, args.gains, args.workers)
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
