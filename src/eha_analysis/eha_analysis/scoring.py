"""Scores of recorded runs and the side-by-side tables of the paper's Tables 2-3.

A run's tracking error is e_k = z_k - z_d(t_k), joined per sample on header.stamp (t_k) of
/eha/state and /eha/reference; the fault onset is the first sample whose truth has
fault_active = 1. Metrics come from :func:`eha_analysis.metrics.tracking_metrics` (mm).
Here in memory (:func:`score_data` of a loaded bag); the same scores from a bag read in
pieces are :mod:`eha_analysis.streamed`'s, which :func:`score_bag` uses where it can.
"""

from __future__ import annotations

import csv
import io
import json
import math
import warnings
from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np

from eha_analysis import bag as bagmod
from eha_analysis.faults import FaultScores, fault_scores
from eha_analysis.faults import rows as fault_rows
from eha_analysis.metrics import rms, tracking_metrics
from eha_analysis.runs import Score, StreamedRun, plant_timing, run_info
from eha_analysis.series import FloatArray, NotStreamable, Series, join
from eha_analysis.streamed import score_stream
from eha_common import registry
from eha_common import topics as node_io

WINDOWS = ('full', 'from_1s', 'pre_fault', 'post_fault')
METRICS = (('erms', 'eRMS'), ('ea', 'ea'), ('emax', 'emax'))
#: {case: (columns, [(trajectory, metric, [value per column])])} of :func:`tables`
Tables = dict[str, tuple[list[str], list[tuple[str, str, list[float | None]]]]]


class Winner(NamedTuple):
    """One row of :func:`winners` (values in mm; runner-up '-' and NaN when alone)."""
    case: str
    trajectory: str
    best: str
    value: float
    runner_up: str
    runner_value: float


def score_data(data: bagmod.BagData) -> Score:
    """Score one decoded bag (:class:`eha_analysis.bag.BagData`) -> a JSON-able dict."""
    series = data.series
    notes = list(data.warnings)
    out: Score = {'bag': str(data.path), 'label': data.label, **run_info(data),
           'finalized': data.finalized, 'missing_topics': list(data.missing),
           'counts': dict(data.counts)}
    state = series.get(node_io.STATE)
    ref = series.get(node_io.REFERENCE)
    truth = series.get(node_io.TRUTH)
    t_fault = None
    if truth is not None:
        active = np.nonzero(truth['fault_active'] >= 0.5)[0]
        if active.size:
            t_fault = float(truth['t'][active[0]])
    out['t_fault'] = t_fault
    out['tracking'] = None
    out['samples'] = 0
    # the error of the true position (truth's z_true); the measured /eha/state only when a
    # bag has no truth (it equals the truth in the canonical ideal scenarios)
    pos, zname = (truth, 'z_true') if truth is not None else (state, 'z')
    if pos is not None and ref is not None:
        state = pos
        ia, (z_d,) = join(state, ref, 'z_d')
        t, e = state['t'][ia], state[zname][ia] - z_d
        if ia.size < max(state['t'].size, ref['t'].size):
            src = node_io.TRUTH if zname == 'z_true' else node_io.STATE
            notes.append(f'{data.path}: {src} and /eha/reference share {ia.size} of '
                         f'{state["t"].size} / {ref["t"].size} samples')
        out['samples'] = int(ia.size)
        out['duration'] = float(t[-1]) if t.size else 0.0
        out['tracking'] = tracking_metrics(t, e, t_fault)
    else:
        notes.append(f'{data.path}: no tracking metrics (needs /eha/plant/truth or /eha/state, '
                     f'and /eha/reference)')
    out['observer_rms'] = {}
    for topic, est, true in ((node_io.SIGMA1, 'sigma1_hat', 'sigma1'),
                             (node_io.SIGMA2, 'sigma2_hat', 'sigma2')):
        if truth is not None and topic in series:
            ia, (val,) = join(series[topic], truth, true)
            out['observer_rms'][true] = rms(series[topic][est][ia] - val)
    cmd = series.get(node_io.COMMAND)
    if cmd is not None:
        out['u_rms'] = rms(cmd['u'])
        out['wa_norm_final'] = float(cmd['wa_norm'][-1])
        out['wc_norm_final'] = float(cmd['wc_norm'][-1])
    out['timing'] = plant_timing(data.diagnostics)
    out['faults'] = _fault_scores(series, truth, ref)
    out['warnings'] = notes
    return out


def _fault_scores(series: dict[str, Series], truth: Series | None,
                  ref: Series | None) -> FaultScores | None:
    """eha_analysis.faults scores on the truth's samples (None without a truth, or when the
    run has neither a fault nor a monitor)."""
    alarm_series = series.get(node_io.ALARM)
    if truth is None or (alarm_series is None and not (truth['fault_active'] >= 0.5).any()):
        return None
    t = truth['t']
    alarm: dict[str, FloatArray] | None = None
    if alarm_series is not None:
        ia, values = join(truth, alarm_series, 'alarm', 'alarm_code', 'cf_hat')
        t = t[ia]
        alarm = dict(zip(('alarm', 'alarm_code', 'cf_hat'), values, strict=True))
    else:
        ia = np.arange(t.size)
    tr: Series = {k: truth[k][ia] for k in ('fault_active', 'fault_code', 'cf') if k in truth}
    e: FloatArray | None = None
    if ref is not None and 'z_true' in truth:
        ib, (z_d,) = join({'t': t}, ref, 'z_d')
        t, e = t[ib], truth['z_true'][ia][ib] - z_d
        tr = {k: v[ib] for k, v in tr.items()}
        alarm = {k: v[ib] for k, v in alarm.items()} if alarm is not None else None
    return fault_scores(t, tr, alarm, e)


def score_bag(path: str | Path,
              reader: str = 'stream') -> tuple[Score, StreamedRun | bagmod.BagData]:
    """Score one bag -> (score, run); warnings in the result.

    Streaming (:func:`eha_analysis.streamed.score_stream`, memory independent of the run's
    length; ``run`` is a :class:`eha_analysis.runs.StreamedRun`) unless the bag is one the
    stream cannot read with the in-memory semantics (:class:`eha_analysis.series.NotStreamable`),
    or ``reader='memory'``: then :func:`eha_analysis.bag.load_bag` + :func:`score_data` (``run``
    is the BagData).
    Raises only BagError (one line naming the bag) for a bag that cannot be scored.
    """
    try:
        with warnings.catch_warnings():
            warnings.simplefilter('ignore', bagmod.BagWarning)
            if reader != 'memory':
                try:
                    return score_stream(path, reader=reader)
                except NotStreamable:
                    pass
            data = bagmod.load_bag(path, reader='rosbags' if reader in ('stream', 'memory')
                                   else reader)
        return score_data(data), data
    except bagmod.BagError:
        raise
    except Exception as exc:  # noqa: BLE001 - whatever is wrong with the bag: one line
        raise bagmod.BagError(f'{path}: cannot be scored ({bagmod._first_line(exc)})') \
            from None


# --------------------------------------------------------------------------- streaming


# --------------------------------------------------------------------------- tables

def _fmt(x: object, digits: int = 4) -> str:
    if x is None:
        return '-'
    if isinstance(x, float):
        if math.isnan(x):
            return 'n/a'
        return f'{x:.{digits}g}'
    return str(x)


def _columns(scores: Sequence[Score]) -> list[str]:
    """Unique column labels: the controller, with the bag label if ambiguous."""
    labels = []
    for s in scores:
        same = [o for o in scores if (o['controller'], o['trajectory'], o['case'])
                == (s['controller'], s['trajectory'], s['case'])]
        labels.append(s['controller'] if len(same) == 1 else f'{s["controller"]} ({s["label"]})')
    return labels


def _order(values: Iterable[str], preferred: Iterable[str]) -> list[str]:
    """values, unique, in the registry's order; unknown ones after, alphabetically."""
    pref = tuple(preferred)
    return sorted(set(values), key=lambda v: (pref.index(v) if v in pref else len(pref), v))


def tables(scores: Sequence[Score], window: str = 'full') -> Tables:
    """{case: (columns, rows)} with rows [(trajectory, metric, [value per column])]."""
    result: Tables = {}
    labels = dict(zip((id(s) for s in scores), _columns(scores), strict=False))
    for case in _order([s['case'] for s in scores], registry.CASE_NAMES):
        group = [s for s in scores if s['case'] == case]
        columns: list[str] = []
        for ctl in _order([s['controller'] for s in group], registry.controller_names()):
            for s in group:
                if s['controller'] == ctl and labels[id(s)] not in columns:
                    columns.append(labels[id(s)])
        rows: list[tuple[str, str, list[float | None]]] = []
        for traj in _order([s['trajectory'] for s in group], registry.TRAJECTORIES):
            for key, name in METRICS:
                values: list[float | None] = []
                for col in columns:
                    match = [s for s in group if s['trajectory'] == traj
                             and labels[id(s)] == col]
                    tr = match[0]['tracking'] if match else None
                    values.append(tr[window][key] if tr and window in tr else None)
                rows.append((traj, f'{name} [mm]', values))
        result[case] = (columns, rows)
    return result


def detail_rows(s: Score) -> list[tuple[str, Any]]:
    """(quantity, value) pairs of one score for the per-bag details."""
    rows: list[tuple[str, Any]] = []
    for window in WINDOWS:
        if s['tracking'] and window in s['tracking']:
            for key, name in METRICS:
                rows.append((f'{name} {window} [mm]', s['tracking'][window][key]))
    for true, value in s['observer_rms'].items():
        unit = 'N' if true == 'sigma1' else 'N/s'
        rows.append((f'RMS({true}_hat - {true}) [{unit}]', value))
    if 'u_rms' in s:
        rows += [('RMS(u) [V]', s['u_rms']), ('norm(wa) final', s['wa_norm_final']),
                 ('norm(wc) final', s['wc_norm_final'])]
    rows.append(('fault onset [s]', s['t_fault']))
    if s.get('faults'):
        rows += [(f'fault: {q}', v) for q, v in fault_rows(s['faults'])]
    for key, value in s['timing'].items():
        rows.append((f'timing: {key}', value))
    return rows


def markdown(scores: Sequence[Score], window: str = 'full') -> str:
    out = []
    for case, (columns, rows) in tables(scores, window).items():
        out.append(f'### {case}: tracking error, window {window}\n')
        out.append('| trajectory | metric | ' + ' | '.join(columns) + ' |')
        out.append('|---|---|' + '---|' * len(columns))
        for traj, metric, values in rows:
            out.append(f'| {traj} | {metric} | ' + ' | '.join(_fmt(v) for v in values) + ' |')
        out.append('')
    out.append('### per run\n')
    labels = [s['label'] for s in scores]
    out.append('| quantity | ' + ' | '.join(labels) + ' |')
    out.append('|---|' + '---|' * len(labels))
    quantities: list[str] = []
    for s in scores:
        for q, _ in detail_rows(s):
            if q not in quantities:
                quantities.append(q)
    per = [dict(detail_rows(s)) for s in scores]
    for q in ['controller', 'trajectory', 'case', 'mode']:
        out.append(f'| {q} | ' + ' | '.join(s[q] for s in scores) + ' |')
    for q in quantities:
        out.append(f'| {q} | ' + ' | '.join(_fmt(p.get(q)) for p in per) + ' |')
    return '\n'.join(out) + '\n'


def to_csv(scores: Sequence[Score]) -> str:
    """Long format: one row per bag x quantity."""
    buf = io.StringIO()
    writer = csv.writer(buf, lineterminator='\n')
    writer.writerow(['bag', 'controller', 'trajectory', 'case', 'mode', 'quantity', 'value'])
    for s in scores:
        for q, v in detail_rows(s):
            writer.writerow([s['label'], s['controller'], s['trajectory'], s['case'], s['mode'],
                             q, '' if v is None else (repr(v) if isinstance(v, float) else v)])
    return buf.getvalue()


def table_csv(scores: Sequence[Score], window: str = 'full') -> str:
    """The Tables 2-3 layout as CSV: case, trajectory, metric, one column per controller."""
    buf = io.StringIO()
    writer = csv.writer(buf, lineterminator='\n')
    for case, (columns, rows) in tables(scores, window).items():
        writer.writerow(['case', 'trajectory', 'metric', *columns])
        for traj, metric, values in rows:
            writer.writerow([case, traj, metric, *('' if v is None else repr(v)
                                                   for v in values)])
    return buf.getvalue()


def _jsonable(x: Any) -> Any:
    if isinstance(x, float) and not math.isfinite(x):
        return None
    if isinstance(x, dict):
        return {k: _jsonable(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_jsonable(v) for v in x]
    if isinstance(x, np.generic):
        return x.item()
    return x


def to_json(scores: Sequence[Score]) -> str:
    return json.dumps(_jsonable(scores), indent=2)


def winners(scores: Sequence[Score], window: str = 'from_1s',
            metric: str = 'erms') -> list[Winner]:
    """[(case, trajectory, best controller, value, runner-up controller, value)]."""
    out = []
    for case in _order([s['case'] for s in scores], registry.CASE_NAMES):
        for traj in _order([s['trajectory'] for s in scores if s['case'] == case],
                           registry.TRAJECTORIES):
            ranked = sorted(
                (s['tracking'][window][metric], s['controller']) for s in scores
                 if s['case'] == case and s['trajectory'] == traj and s['tracking']
                 and window in s['tracking']
                 and math.isfinite(s['tracking'][window][metric]))
            if ranked:
                runner = ranked[1] if len(ranked) > 1 else (float('nan'), '-')
                out.append(Winner(case, traj, ranked[0][1], ranked[0][0], runner[1],
                                  runner[0]))
    return out


# --------------------------------------------------------------------------- twins

