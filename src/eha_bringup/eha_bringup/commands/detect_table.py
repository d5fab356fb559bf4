"""The validation table of ``eha detect`` as markdown (:func:`markdown`, one profile's
detection probability, isolation accuracy, delays and false alarms) and its place in
docs/faults.md between the generated markers (:func:`put_in_docs`)."""

import math
import os
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from eha_bringup import detection as D
from eha_bringup.commands import UsageError

ANCHOR = '<!-- eha detect tables -->'
BEGIN = '<!-- eha detect {profile}: begin (generated, do not edit) -->'
END = '<!-- eha detect {profile}: end -->'


def _f(x: float | None, fmt: str = '.3f') -> str:
    return '-' if x is None or (isinstance(x, float) and not math.isfinite(x)) else \
        format(x, fmt)


def _source(res: Mapping[str, Any]) -> str:
    """Which degradations decide that a grid point matters (eha detect's ``curves``)."""
    c = res.get('curves')
    if not c:
        return 'the validation\'s own runs decide (no tolerance curves of this profile)'
    return (f'on the tolerance curves of `eha tolerance` where they hold the point: '
            f'{c["path"]}, {c["runs_per_point"]} runs per point, controllers '
            f'{", ".join(c["controllers"] or [])}, trajectories '
            f'{", ".join(c["trajectories"] or [])}, gains {c["gains"]}; elsewhere the '
            'validation\'s own runs')


def _decided(row: Mapping[str, Any]) -> str:
    """'curves: <largest median>' or 'runs' for the per-grid-point table."""
    if row.get('decided_by') != 'curves':
        return 'runs'
    c, v = max(row['curve_degradation'].items(), key=lambda kv: kv[1])
    return f'curves: {c} {v:.2f}'


def markdown(res: Mapping[str, Any]) -> str:
    cal = res['calibration']
    det = res.get('deterministic')
    seeds = (f'seed {res["held_out_seeds"][0]} (the profile is deterministic: every seed '
             'gives the same run, so each controller x trajectory x severity is one distinct '
             'run)') if det else (
        f'held-out seeds {res["held_out_seeds"][0]}..{res["held_out_seeds"][1]} '
        f'(fault-free, 30 s), fault runs on seeds {res["fault_seeds"][0]}..'
        f'{res["fault_seeds"][1]} spread over the grid points, controllers and trajectories')
    lines = [f'#### Profile `{res["profile"]}`', '',
             (f'`{res["command"]}`' + (f' (thresholds: `{res["calibration_command"]}`)'
                                        if res.get('calibration_command') else ''))
             if res.get('command') else '', '',
             f'Calibration: seeds {cal["calibration_seeds"][0]}..{cal["calibration_seeds"][1]}'
             f' ({cal["runs"]} fault-free case1 runs: {", ".join(cal["controllers"])} x '
             f'{", ".join(cal["trajectories"])} x gains {", ".join(cal["gains"])}), quantile '
             f'{cal["quantile"]:g}, margin {cal["margin"]:g}, floors '
             + ', '.join(f'`{k}` {v:g}' for k, v in cal.get('floors', {}).items())
             + f'. Validation: {seeds}; controllers {", ".join(res["controllers"])}, '
             f'trajectories {", ".join(res["trajectories"])} ('
             + (('held out of calibration: ' + ', '.join(held)) if (held := [
                 t for t in res['trajectories'] if t not in cal['trajectories']]) else
                'every one also in the calibration, on its seeds')
             + f'), gains {res["gains"]}; fault runs {res["fault_duration"]:g} s, onset 10 s, '
             'each with its fault-free twin (same seed, controller, trajectory; severity 0).',
             '']
    by = cal.get('by_controller') or {}
    lines += ['| ' + ' | '.join(['threshold', 'pooled (other controllers)', *by]) + ' |',
              '|---|---|' + '---|' * len(by)]
    for name, row, _c in D.STATS:
        lines.append('| ' + ' | '.join([f'`{row}` ({name})', f'{cal["thresholds"][row]:.3g}',
                                        *(f'{by[c][row]:.3g}' for c in by)]) + ' |')
    if by:
        lines += ['', 'The monitor applies the column of the controller that runs (its '
                  '`monitor.<controller>.<threshold>` rows, each from that controller\'s '
                  'calibration runs alone), the pooled one for any other controller.']
    fa = res['false_alarms']['applied']
    lines += ['', f'False alarms: **{fa["alarms"]} of {fa["runs"]}** fault-free held-out runs '
              f'({100 * fa["rate"]:.1f} % per 30 s run; by check: '
              + (', '.join(f'{k} {v}' for k, v in fa['by_check'].items() if v) or 'none')
              + '; by trajectory: '
              + ', '.join(f'{k} {v}' for k, v in fa.get('by_trajectory', {}).items())
              + ')' + (f'; {len(res["lost_tracking"])} runs lost tracking (not counted)'
                       if res['lost_tracking'] else '') + '.', '',
              'Per fault type, pooled over the grid points that matter (some controller\'s '
              'median degradation >= 1.2 against the fault-free twins, '
              + _source(res) + '):', '',
              '| fault | grid points (that matter) | smallest magnitude that matters | runs | '
              'detected | detected + isolated | delay median [s] | delay p95 [s] |',
              '|---|---|---|---|---|---|---|---|']
    for label, sm in res.get('summary', {}).items():
        s = sm['by_set']['applied']
        small = sm['smallest_that_matters']
        lines.append(f'| {label} | {sm["points"]} ({sm["points_that_matter"]}) | '
                     f'{"-" if small is None else format(small, ".3g")} | {s["n"]} | '
                     f'{100 * s["detected"]:.1f} % | **{100 * s["isolated"]:.1f} %** | '
                     f'{_f(s["delay_median"])} | {_f(s["delay_p95"])} |')
    lines += ['', 'Per grid point (tolerance grid, eha_bringup.tolerance.SEVERITIES; magnitude '
              'in its unit, docs/faults.md section 5):', '',
              '| fault | magnitude (severity) | runs | degradation (median per controller: '
              'these runs) | matters (decided by) | detected | isolated | named (runs) | '
              'delay median [s] | delay p95 [s] |', '|---|---|---|---|---|---|---|---|---|---|']
    for row in res['faults']:
        s = row['by_set']['applied']
        deg = ', '.join(f'{c} {v:.2f}' for c, v in sorted(row['degradation'].items()))
        lost = f' (+{row["lost_tracking"]} lost tracking)' if row['lost_tracking'] else ''
        lines.append(f'| {row["fault"]} | {row.get("magnitude", math.nan):.3g} '
                     f'({row["severity"]:.3g}) | {row["runs"]}{lost} | {deg or "-"} '
                     f'| {"yes" if row["matters"] else "no"} ({_decided(row)}) | '
                     f'{100 * s["detected"]:.0f} % | '
                     f'{100 * s["isolated"]:.0f} % | '
                     + (', '.join(f'{k} {v}' for k, v in s['named'].items()) or '-')
                     + f' | {_f(s["delay_median"])} | {_f(s["delay_p95"])} |')
    lines += ['', 'Threshold quantile (margin as above) vs false alarms vs detection (the '
              'same runs, alarm_step over the recorded residuals; detection = correctly '
              'isolated, pooled over the runs at points that matter, per fault type):', '',
              '| thresholds | false alarms | '
              + ' | '.join(res.get('summary', {})) + ' |',
              '|---|---|' + '---|' * len(res.get('summary', {}))]
    for lab in res['false_alarms']:
        f = res['false_alarms'][lab]
        cells = [f'{100 * sm["by_set"][lab]["isolated"]:.0f} %'
                 for sm in res.get('summary', {}).values()]
        lines.append(f'| {lab} | {f["alarms"]}/{f["runs"]} ({100 * f["rate"]:.1f} %) | '
                     + ' | '.join(cells) + ' |')
    return '\n'.join(lines) + '\n'


def put_in_docs(profile: str, text: str, path: str | Path | None = None) -> Path:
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
