"""The scores of :mod:`eha_analysis.scoring` from bags read in pieces (eha_analysis.stream):
running sums, memory independent of the run's length; and a run paired with its fault-free
twin the same way (:func:`paired_from_bags`).
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Iterator
from pathlib import Path

import numpy as np

from eha_analysis import bag as bagmod
from eha_analysis.faults import FaultAccumulator, FaultScores, fault_scores
from eha_analysis.metrics import RunningStats, TrackingAccumulator
from eha_analysis.paired import PairedScores
from eha_analysis.paired_stream import PairedStream
from eha_analysis.runs import CURVES, Score, StreamedRun, plant_timing, run_info
from eha_analysis.series import Envelope, FloatArray, NotStreamable, Series, StreamJoin
from eha_analysis.stream import BagStream
from eha_common import topics as node_io


def _error_piece(j: StreamJoin, batch: dict[str, Series], topic: str,
                 field: str) -> tuple[FloatArray, FloatArray] | None:
    """Feed ``batch``'s position (``field`` of ``topic``) and reference to the join ``j``
    (a StreamJoin(2)) -> (t [s], e = position - z_d [m]) of the samples it completes, or
    None."""
    R = node_io.REFERENCE
    if topic in batch:
        j.add(0, batch[topic]['t'], {'t': batch[topic]['t'], 'z': batch[topic][field]})
    if R in batch:
        j.add(1, batch[R]['t'], {'z_d': batch[R]['z_d']})
    _k, got = j.pop()
    if got is not None and got[0]['t'].size:
        return got[0]['t'], got[0]['z'] - got[1]['z_d']
    return None


def score_stream(path: str | Path, reader: str = 'stream',
                 curves: bool = True) -> tuple[Score, StreamedRun]:
    """:func:`score_data` of a bag read chunk by chunk (eha_analysis.stream) -> (score,
    :class:`StreamedRun`). Every sum is a running sum (metrics.RunningStats: equal to the
    in-memory scores to about 1e-15 relative; counts, maxima, times and flags exactly).
    Raises NotStreamable for bags it cannot read with load_bag's semantics."""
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
    last_true: float | None = None
    last_state: float | None = None
    obs = {tp: RunningStats() for tp in j_obs}
    u_stats = RunningStats()
    w_final: tuple[float, float] | None = None
    faults = FaultAccumulator()
    t_fault: float | None = None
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
        piece = _error_piece(j_true, batch, T, 'z_true') if j_true is not None else None
        if piece is not None:
            t, e = piece
            track_true.add(t, e, t_fault)
            n_true += t.size
            last_true = float(t[-1])
            if curves:
                env['e_true'].add(t, e * 1e3)
        piece = _error_piece(j_state, batch, S, 'z') if j_state is not None else None
        if piece is not None:
            t, e = piece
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
                    fcols: Series
                    if tp == T:
                        fcols = {k: c[k] for k in ('t', 'fault_active', 'fault_code', 'cf',
                                                   'z_true')}
                    elif tp == R:
                        fcols = {'z_d': c['z_d']}
                    else:
                        fcols = {k: c[k] for k in ('alarm', 'alarm_code', 'cf_hat')}
                    j_fault.add(i, c['t'], fcols)
            _k, got = j_fault.pop()
            if got is not None and got[0]['t'].size:
                tr = got[0]
                al = got[f_topics.index(node_io.ALARM)] if node_io.ALARM in f_topics else None
                e_f = tr['z_true'] - got[f_topics.index(R)]['z_d'] if R in f_topics else None
                faults.add(tr['t'], {k: tr[k] for k in ('fault_active', 'fault_code', 'cf')},
                           al, e_f)
    for tp in node_io.SAMPLED_TOPICS:
        if present[tp] and n_samples[tp] == 0:
            raise NotStreamable(f'{tp}: listed but empty')
    out: Score = {'bag': str(stream.path), 'label': stream.path.name.removesuffix('.mcap')}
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
        out['duration'] = float(last) if n and last is not None else 0.0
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
        assert w_final is not None          # a listed topic has samples (checked above)
        out['wa_norm_final'], out['wc_norm_final'] = w_final
    out['timing'] = plant_timing(stream.diagnostics)
    if not present[T] or (not present[node_io.ALARM] and not any_active):
        out['faults'] = None
    else:
        out['faults'] = faults.result() if faults.n else _empty_faults(
            present[node_io.ALARM], present[R])
    out['warnings'] = notes
    return out, run



def _empty_faults(monitor: bool, has_ref: bool) -> FaultScores:
    """fault_scores of no common sample."""
    empty = np.empty(0)
    return fault_scores(empty, {'fault_active': empty, 'fault_code': empty, 'cf': empty},
                        {'alarm': empty, 'alarm_code': empty, 'cf_hat': empty}
                        if monitor else None, empty if has_ref else None)



class TruthErrors:
    """The error of the true position, e = z_true - z_d [m], on a bag's truth samples that
    have a reference, in stamp order and in pieces: iterate for (t, e) arrays; afterwards
    ``has`` says whether the bag had both topics. The streamed form of what
    ``eha score --twin`` pairs (eha_bringup.commands.score._error); NotStreamable where the
    stamps do not increase."""

    def __init__(self, path: str | Path, reader: str = 'stream') -> None:
        self.path = path
        self.reader = reader
        self.has: bool | None = None

    def __iter__(self) -> Iterator[tuple[FloatArray, FloatArray]]:
        T, R = node_io.TRUTH, node_io.REFERENCE
        bs = BagStream(self.path, self.reader)
        j = StreamJoin(2)
        with warnings.catch_warnings():
            warnings.simplefilter('ignore', bagmod.BagWarning)
            for batch in bs.batches():
                piece = _error_piece(j, batch, T, 'z_true')
                if piece is not None:
                    yield piece
        self.has = bs.counts.get(T, 0) > 0 and bs.counts.get(R, 0) > 0



def paired_from_bags(run_path: str | Path, twin_path: str | Path, t_onset: float | None,
                     reader: str = 'stream') -> PairedScores | None:
    """eha_analysis.paired.paired_scores of a recorded run against its fault-free twin's
    bag, both read in pieces (:class:`TruthErrors`) and joined on t_k
    (paired_stream.PairedStream: memory independent of the runs' length); None when either bag
    lacks the truth or the reference. NotStreamable / BagError as the stream raises them."""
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
