"""Scores of recorded runs and the side-by-side tables of the paper's Tables 2-3.

A run's tracking error is e_k = z_k - z_d(t_k), joined per sample on header.stamp (t_k) of
/eha/state and /eha/reference; the fault onset is the first sample whose truth has
fault_active = 1. Metrics come from :func:`eha_analysis.metrics.tracking_metrics` (mm).
"""

from __future__ import annotations

import csv
import io
import json
import math
import re
import warnings
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from eha_analysis import bag as bagmod
from eha_analysis.metrics import rms, tracking_metrics
from eha_common import registry
from eha_common import topics as node_io

WINDOWS = ('full', 'from_1s', 'pre_fault', 'post_fault')
METRICS = (('erms', 'eRMS'), ('ea', 'ea'), ('emax', 'emax'))
#: Order of the timing keys the plant publishes (others follow alphabetically).
TIMING_KEYS = ('mode', 'steps', 'speed_factor', 'period_jitter_p50_us', 'period_jitter_p99_us',
               'latency_p50_us', 'latency_p99_us', 'late_commands', 'missed_commands',
               'watchdog_trips', 'on_time_fraction')


def choices():
    """{run key: known values in report order} (from eha_common.registry)."""
    return {'controller': registry.controller_names(), 'trajectory': registry.TRAJECTORIES,
            'case': registry.CASE_NAMES, 'mode': registry.MODES}


def _stamps_ns(t):
    return np.round(np.asarray(t) * 1e9).astype(np.int64)


def join(a, b, *fields_b):
    """Values of ``fields_b`` of series b at the samples of series a (matched on t_k)."""
    ka, kb = _stamps_ns(a['t']), _stamps_ns(b['t'])
    _, ia, ib = np.intersect1d(ka, kb, assume_unique=False, return_indices=True)
    return ia, [b[f][ib] for f in fields_b]


def run_info(data):
    """controller / trajectory / case / mode of a run, per key from the first source that has
    it: metadata.yaml custom_data (the recorder writes it), params.yaml beside the bag, the
    bag's name (tokens that are registry names); '?' only if none has it."""
    sources = [getattr(data, 'custom_data', None) or {}, data.params or {}]
    info = {}
    tokens = re.split(r'[_/]', data.label)
    for key, known in choices().items():
        value = next((src[key] for src in sources
                      if src.get(key) not in (None, '', '?')), None)
        if value is None:
            value = next((tok for tok in tokens if tok in known), None)
        info[key] = str(value) if value is not None else '?'
    return info


def plant_timing(diagnostics):
    """Key-values of the plant's last diagnostics status, in TIMING_KEYS order."""
    for name, values in diagnostics.items():
        if 'plant' in name:
            keys = [k for k in TIMING_KEYS if k in values]
            keys += sorted(k for k in values if k not in TIMING_KEYS)
            return {k: values[k] for k in keys}
    return {}


def score_data(data):
    """Score one decoded bag (:class:`eha_analysis.bag.BagData`) -> a JSON-able dict."""
    series = data.series
    notes = list(data.warnings)
    out = {'bag': str(data.path), 'label': data.label, **run_info(data),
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


def _fault_scores(series, truth, ref):
    """eha_analysis.faults scores on the truth's samples (None without a truth, or when the
    run has neither a fault nor a monitor)."""
    from eha_analysis.faults import fault_scores
    alarm_series = series.get(node_io.ALARM)
    if truth is None or (alarm_series is None and not (truth['fault_active'] >= 0.5).any()):
        return None
    t = truth['t']
    alarm = None
    if alarm_series is not None:
        ia, values = join(truth, alarm_series, 'alarm', 'alarm_code', 'cf_hat')
        t = t[ia]
        alarm = dict(zip(('alarm', 'alarm_code', 'cf_hat'), values, strict=True))
    else:
        ia = np.arange(t.size)
    tr = {k: truth[k][ia] for k in ('fault_active', 'fault_code', 'cf') if k in truth}
    e = None
    if ref is not None and 'z_true' in truth:
        ib, (z_d,) = join({'t': t}, ref, 'z_d')
        t, e = t[ib], truth['z_true'][ia][ib] - z_d
        tr = {k: v[ib] for k, v in tr.items()}
        alarm = {k: v[ib] for k, v in alarm.items()} if alarm is not None else None
    return fault_scores(t, tr, alarm, e)


def score_bag(path, reader='stream'):
    """Score one bag -> (score, run); warnings in the result.

    Streaming (:func:`score_stream`, memory independent of the run's length; ``run`` is a
    :class:`StreamedRun`) unless the bag is one the stream cannot read with the in-memory
    semantics (:class:`eha_analysis.stream.NotStreamable`), or ``reader='memory'``: then
    :func:`eha_analysis.bag.load_bag` + :func:`score_data` (``run`` is the BagData).
    Raises only BagError (one line naming the bag) for a bag that cannot be scored.
    """
    from eha_analysis.stream import NotStreamable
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

#: the curves the figures draw: name -> (topic, field or (field, minus topic, field), scale)
CURVES = {
    'z_d': (node_io.REFERENCE, 'z_d', 1e3),
    'z': (node_io.STATE, 'z', 1e3),
    'sigma1': (node_io.TRUTH, 'sigma1', 1.0),
    'sigma2': (node_io.TRUTH, 'sigma2', 1.0),
    'sigma1_hat': (node_io.SIGMA1, 'sigma1_hat', 1.0),
    'sigma2_hat': (node_io.SIGMA2, 'sigma2_hat', 1.0),
    'wa_norm': (node_io.COMMAND, 'wa_norm', 1.0),
    'wc_norm': (node_io.COMMAND, 'wc_norm', 1.0),
}


@dataclass
class StreamedRun:
    """What a streamed score keeps of a bag for the figures and labels: envelopes
    (``curves``: name -> (t, y), see :data:`CURVES`, plus 'e' = z - z_d and 'e_true' =
    z_true - z_d in mm) and which of them are not all zero; memory independent of length."""
    path: Path
    curves: dict
    nonzero: dict
    topics: set
    params: dict
    custom_data: dict
    finalized: bool
    warnings: list
    missing: list

    @property
    def label(self):
        return self.path.name.removesuffix('.mcap')


def score_stream(path, reader='stream', curves=True):
    """:func:`score_data` of a bag read chunk by chunk (eha_analysis.stream) -> (score,
    :class:`StreamedRun`). Every sum is a running sum (metrics.RunningStats: equal to the
    in-memory scores to about 1e-15 relative; counts, maxima, times and flags exactly).
    Raises NotStreamable for bags it cannot read with load_bag's semantics."""
    from eha_analysis.faults import FaultAccumulator
    from eha_analysis.metrics import RunningStats, TrackingAccumulator
    from eha_analysis.stream import BagStream, Envelope, NotStreamable, StreamJoin
    stream = BagStream(path, reader)
    S, R, T = node_io.STATE, node_io.REFERENCE, node_io.TRUTH
    present = {tp: (stream.expected(tp) is not False) for tp in node_io.SAMPLED_TOPICS}
    use_truth = present[T]
    n_samples = dict.fromkeys(node_io.SAMPLED_TOPICS, 0)
    j_true = StreamJoin(2) if present[T] and present[R] else None
    j_state = StreamJoin(2) if present[S] and present[R] else None
    j_obs = {tp: StreamJoin(2) for tp in (node_io.SIGMA1, node_io.SIGMA2)
             if present[tp] and present[T]}
    f_topics = [T] + [tp for tp in (node_io.ALARM, R) if present[tp]]
    j_fault = StreamJoin(len(f_topics)) if present[T] else None
    track_true, track_state = TrackingAccumulator(), TrackingAccumulator()
    n_true = n_state = 0
    last_true = last_state = None
    obs = {tp: RunningStats() for tp in j_obs}
    u_stats = RunningStats()
    w_final = None
    faults = FaultAccumulator()
    t_fault = None
    any_active = False
    env = {name: Envelope() for name in (*CURVES, 'e', 'e_true')} if curves else {}
    for batch in stream.batches():
        for tp, cols in batch.items():
            n_samples[tp] += cols['t'].size
            if not present[tp]:
                raise NotStreamable(f'{tp}: samples in a topic listed empty')
        truth = batch.get(T)
        if truth is not None:
            active = np.nonzero(truth['fault_active'] >= 0.5)[0]
            if active.size:
                any_active = True
                if t_fault is None:
                    t_fault = float(truth['t'][active[0]])
        for name, (tp, fld, scale) in CURVES.items():
            if curves and tp in batch:
                env[name].add(batch[tp]['t'], batch[tp][fld] * scale if scale != 1.0
                              else batch[tp][fld])
        if j_true is not None:
            if T in batch:
                j_true.add(0, truth['t'], {'t': truth['t'], 'z': truth['z_true']})
            if R in batch:
                j_true.add(1, batch[R]['t'], {'z_d': batch[R]['z_d']})
            _k, got = j_true.pop()
            if got is not None and got[0]['t'].size:
                t, e = got[0]['t'], got[0]['z'] - got[1]['z_d']
                track_true.add(t, e, t_fault)
                n_true += t.size
                last_true = float(t[-1])
                if curves:
                    env['e_true'].add(t, e * 1e3)
        if j_state is not None:
            if S in batch:
                j_state.add(0, batch[S]['t'], {'t': batch[S]['t'], 'z': batch[S]['z']})
            if R in batch:
                j_state.add(1, batch[R]['t'], {'z_d': batch[R]['z_d']})
            _k, got = j_state.pop()
            if got is not None and got[0]['t'].size:
                t, e = got[0]['t'], got[0]['z'] - got[1]['z_d']
                if not use_truth:
                    track_state.add(t, e, None)
                n_state += t.size
                last_state = float(t[-1])
                if curves:
                    env['e'].add(t, e * 1e3)
        for tp, (est, true) in ((node_io.SIGMA1, ('sigma1_hat', 'sigma1')),
                                (node_io.SIGMA2, ('sigma2_hat', 'sigma2'))):
            if tp in j_obs:
                if tp in batch:
                    j_obs[tp].add(0, batch[tp]['t'], {'v': batch[tp][est]})
                if truth is not None:
                    j_obs[tp].add(1, truth['t'], {'v': truth[true]})
                _k, got = j_obs[tp].pop()
                if got is not None:
                    obs[tp].add(got[0]['v'] - got[1]['v'])
        cmd = batch.get(node_io.COMMAND)
        if cmd is not None:
            u_stats.add(cmd['u'])
            w_final = (float(cmd['wa_norm'][-1]), float(cmd['wc_norm'][-1]))
        if j_fault is not None:
            for i, tp in enumerate(f_topics):
                if tp in batch:
                    c = batch[tp]
                    if tp == T:
                        cols = {k: c[k] for k in ('t', 'fault_active', 'fault_code', 'cf',
                                                  'z_true')}
                    elif tp == R:
                        cols = {'z_d': c['z_d']}
                    else:
                        cols = {k: c[k] for k in ('alarm', 'alarm_code', 'cf_hat')}
                    j_fault.add(i, c['t'], cols)
            _k, got = j_fault.pop()
            if got is not None and got[0]['t'].size:
                tr = got[0]
                al = got[f_topics.index(node_io.ALARM)] if node_io.ALARM in f_topics else None
                e = tr['z_true'] - got[f_topics.index(R)]['z_d'] if R in f_topics else None
                faults.add(tr['t'], {k: tr[k] for k in ('fault_active', 'fault_code', 'cf')},
                           al, e)
    for tp in node_io.SAMPLED_TOPICS:
        if present[tp] and n_samples[tp] == 0:
            raise NotStreamable(f'{tp}: listed but empty')
    out = {'bag': str(stream.path), 'label': stream.path.name.removesuffix('.mcap')}
    run = StreamedRun(path=stream.path, curves={k: v.curve() for k, v in env.items()},
                      nonzero={k: v.nonzero for k, v in env.items()},
                      topics={tp for tp in node_io.SAMPLED_TOPICS if n_samples[tp]},
                      params=stream.bag.params, custom_data=stream.bag.custom_data,
                      finalized=stream.bag.finalized, warnings=list(stream.warnings),
                      missing=list(stream.missing))
    notes = list(stream.warnings)
    out.update({**run_info(run), 'finalized': run.finalized,
                'missing_topics': list(run.missing), 'counts': dict(stream.counts)})
    out['t_fault'] = t_fault if present[T] else None
    out['tracking'] = None
    out['samples'] = 0
    pos_topic = T if use_truth else S
    if present[pos_topic] and present[R]:
        n, last, acc = (n_true, last_true, track_true) if use_truth else \
            (n_state, last_state, track_state)
        if n < max(n_samples[pos_topic], n_samples[R]):
            notes.append(f'{run.path}: {pos_topic} and /eha/reference share {n} of '
                         f'{n_samples[pos_topic]} / {n_samples[R]} samples')
        out['samples'] = int(n)
        out['duration'] = float(last) if n else 0.0
        out['tracking'] = acc.result(t_fault if use_truth else None)
    else:
        notes.append(f'{run.path}: no tracking metrics (needs /eha/plant/truth or /eha/state, '
                     f'and /eha/reference)')
    out['observer_rms'] = {}
    for tp, true in ((node_io.SIGMA1, 'sigma1'), (node_io.SIGMA2, 'sigma2')):
        if tp in obs:
            out['observer_rms'][true] = float(np.sqrt(obs[tp].mean_square()))
    if present[node_io.COMMAND]:
        out['u_rms'] = float(np.sqrt(u_stats.mean_square()))
        out['wa_norm_final'], out['wc_norm_final'] = w_final
    out['timing'] = plant_timing(stream.diagnostics)
    if not present[T] or (not present[node_io.ALARM] and not any_active):
        out['faults'] = None
    else:
        out['faults'] = faults.result() if faults.n else _empty_faults(
            present[node_io.ALARM], present[R])
    out['warnings'] = notes
    return out, run


def _empty_faults(monitor, has_ref):
    """fault_scores of no common sample."""
    from eha_analysis.faults import fault_scores
    empty = np.empty(0)
    return fault_scores(empty, {'fault_active': empty, 'fault_code': empty, 'cf': empty},
                        {'alarm': empty, 'alarm_code': empty, 'cf_hat': empty}
                        if monitor else None, empty if has_ref else None)


# --------------------------------------------------------------------------- tables

def _fmt(x, digits=4):
    if x is None:
        return '-'
    if isinstance(x, float):
        if math.isnan(x):
            return 'n/a'
        return f'{x:.{digits}g}'
    return str(x)


def _columns(scores):
    """Unique column labels: the controller, with the bag label if ambiguous."""
    labels = []
    for s in scores:
        same = [o for o in scores if (o['controller'], o['trajectory'], o['case'])
                == (s['controller'], s['trajectory'], s['case'])]
        labels.append(s['controller'] if len(same) == 1 else f'{s["controller"]} ({s["label"]})')
    return labels


def _order(values, preferred):
    """values, unique, in the registry's order; unknown ones after, alphabetically."""
    preferred = tuple(preferred)
    return sorted(set(values), key=lambda v: (preferred.index(v) if v in preferred
                                              else len(preferred), v))


def tables(scores, window='full'):
    """{case: (columns, rows)} with rows [(trajectory, metric, [value per column])]."""
    result = {}
    labels = dict(zip((id(s) for s in scores), _columns(scores), strict=False))
    for case in _order([s['case'] for s in scores], registry.CASE_NAMES):
        group = [s for s in scores if s['case'] == case]
        columns = []
        for ctl in _order([s['controller'] for s in group], registry.controller_names()):
            for s in group:
                if s['controller'] == ctl and labels[id(s)] not in columns:
                    columns.append(labels[id(s)])
        rows = []
        for traj in _order([s['trajectory'] for s in group], registry.TRAJECTORIES):
            for key, name in METRICS:
                values = []
                for col in columns:
                    match = [s for s in group if s['trajectory'] == traj
                             and labels[id(s)] == col]
                    tr = match[0]['tracking'] if match else None
                    values.append(tr[window][key] if tr and window in tr else None)
                rows.append((traj, f'{name} [mm]', values))
        result[case] = (columns, rows)
    return result


def detail_rows(s):
    """(quantity, value) pairs of one score for the per-bag details."""
    rows = []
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
        from eha_analysis.faults import rows as fault_rows
        rows += [(f'fault: {q}', v) for q, v in fault_rows(s['faults'])]
    for key, value in s['timing'].items():
        rows.append((f'timing: {key}', value))
    return rows


def markdown(scores, window='full'):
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
    quantities = []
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


def to_csv(scores):
    """Long format: one row per bag x quantity."""
    buf = io.StringIO()
    writer = csv.writer(buf, lineterminator='\n')
    writer.writerow(['bag', 'controller', 'trajectory', 'case', 'mode', 'quantity', 'value'])
    for s in scores:
        for q, v in detail_rows(s):
            writer.writerow([s['label'], s['controller'], s['trajectory'], s['case'], s['mode'],
                             q, '' if v is None else (repr(v) if isinstance(v, float) else v)])
    return buf.getvalue()


def table_csv(scores, window='full'):
    """The Tables 2-3 layout as CSV: case, trajectory, metric, one column per controller."""
    buf = io.StringIO()
    writer = csv.writer(buf, lineterminator='\n')
    for case, (columns, rows) in tables(scores, window).items():
        writer.writerow(['case', 'trajectory', 'metric', *columns])
        for traj, metric, values in rows:
            writer.writerow([case, traj, metric, *('' if v is None else repr(v)
                                                   for v in values)])
    return buf.getvalue()


def _jsonable(x):
    if isinstance(x, float) and not math.isfinite(x):
        return None
    if isinstance(x, dict):
        return {k: _jsonable(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_jsonable(v) for v in x]
    if isinstance(x, np.generic):
        return x.item()
    return x


def to_json(scores):
    return json.dumps(_jsonable(scores), indent=2)


def winners(scores, window='from_1s', metric='erms'):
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
                out.append((case, traj, ranked[0][1], ranked[0][0], runner[1], runner[0]))
    return out


# --------------------------------------------------------------------------- twins

def paired_from_bags(run_path, twin_path, t_onset, reader='stream'):
    """eha_analysis.paired.paired_scores of a recorded run against its fault-free twin's
    bag, both read in pieces (eha_analysis.stream.TruthErrors) and joined on t_k
    (paired.PairedStream: memory independent of the runs' length); None when either bag
    lacks the truth or the reference. NotStreamable / BagError as the stream raises them."""
    from eha_analysis.paired import PairedStream
    from eha_analysis.stream import StreamJoin, TruthErrors
    sources = [TruthErrors(run_path, reader), TruthErrors(twin_path, reader)]
    its = [iter(s) for s in sources]
    last = [-math.inf, -math.inf]
    done = [False, False]
    j = StreamJoin(2)
    acc = PairedStream()
    while not all(done):
        # read on in the one that is behind: the join holds little of the other
        i = min((k for k in (0, 1) if not done[k]), key=lambda k: last[k])
        piece = next(its[i], None)
        if piece is None:
            done[i] = True
            continue
        t, e = piece
        j.add(i, t, {'t': t, 'e': e} if i == 0 else {'e': e})
        last[i] = float(t[-1])
        _k, got = j.pop()
        if got is not None and got[0]['t'].size:
            acc.add(got[0]['t'], got[0]['e'], got[1]['e'])
    if not (sources[0].has and sources[1].has):
        acc.close()
        return None
    return acc.result(t_onset)
