"""Fault scoring (docs/faults.md): detection, estimation and recovery of one run with a fault.

Pure numpy (no ROS). Inputs are per-sample arrays on the plant's stamps t_k: the truth's
``fault_active`` / ``fault_code`` / ``cf``, the monitor's ``alarm`` / ``alarm_code`` /
``cf_hat`` (eha_common.topics.LAYOUTS) and the tracking error e of the true position.

Definitions (t_f: first sample with fault_active = 1; t_a: first sample with alarm = 1):

- ``detection_delay`` = t_a - t_f when t_a >= t_f (None: not detected);
- ``false_alarm``: an alarm before t_f (or at all in a run without a fault);
  ``false_alarm_time``: the first such t_a;
- ``isolated``: the type the monitor names first (the lowest bit of alarm_code at t_a) and
  ``isolated_correctly``: it is one of the types acting at t_a;
- ``cf_hat_error``: RMS(cf_hat - cf) over t >= t_f + ``SETTLE`` (leakage runs), with
  ``cf_hat_final`` / ``cf_final`` at the end;
- tracking before and after the fault: eRMS, ea, emax [mm] over [1 s, t_f) and [t_f, end];
- ``paired``: the run against its fault-free twin (eha_analysis.paired: degradation, peak
  deviation, recovery time) when the twin's error ``e_twin`` is given; None otherwise, and
  ``paired_note`` says so in one line (absolute metrics only).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any, TypedDict

import numpy as np
import numpy.typing as npt

from eha_analysis import paired
from eha_analysis.metrics import RunningStats, Stats, TrackingAccumulator, tracking_metrics
from eha_analysis.series import FloatArray, NotStreamable, SampleSteps
from eha_common import registry

SETTLE = 1.0             # s after the onset before cf_hat is scored
# the former recovery time's band and window, which FaultAccumulator still tracks (its
# result reports the paired metrics' keys instead: no twin in a stream)
RECOVERY_FACTOR = 2.0
RECOVERY_FLOOR = 1e-6
RECOVERY_WINDOW = 0.1


class FaultScores(TypedDict):
    """What :func:`fault_scores` (and :meth:`FaultAccumulator.result`) return (module
    docstring; times [s], tracking [mm])."""
    t_fault: float | None
    fault_types: list[str]
    t_alarm: float | None
    detection_delay: float | None
    false_alarm: bool
    false_alarm_time: float | None
    detected: list[str]
    isolated: str | None
    isolated_correctly: bool | None
    cf_hat_error: float | None
    cf_hat_final: float | None
    cf_final: float | None
    pre_fault: Stats | None
    post_fault: Stats | None
    paired: paired.PairedScores | None
    paired_note: str | None
    monitor: bool


def _first(mask: npt.NDArray[np.bool_]) -> int | None:
    idx = np.nonzero(mask)[0]
    return int(idx[0]) if idx.size else None


def _lowest(code: float) -> str | None:
    names = registry.fault_names(code)
    return names[0] if names else None


def fault_scores(t: npt.ArrayLike, truth: Mapping[str, npt.ArrayLike],
                 alarm: Mapping[str, npt.ArrayLike] | None = None,
                 e: npt.ArrayLike | None = None,
                 e_twin: npt.ArrayLike | None = None) -> FaultScores:
    """Scores of one run -> JSON-able dict. ``truth``: {'fault_active', 'fault_code', 'cf'}
    arrays on ``t``; ``alarm``: {'alarm', 'alarm_code', 'cf_hat'} arrays on ``t`` (None: no
    monitor recorded); ``e``: tracking error [m] on ``t`` (None: no tracking scores);
    ``e_twin``: the fault-free twin's error on ``t`` (None: no paired scores)."""
    t = np.asarray(t, float)
    assert isinstance(t, np.ndarray)
    active = np.asarray(truth['fault_active'], float) >= 0.5
    i_f = _first(active)
    t_f = float(t[i_f]) if i_f is not None else None
    codes = np.asarray(truth.get('fault_code', active.astype(float)), float)
    union = 0
    for c in np.unique(np.round(codes[active])).astype(int) if active.any() else ():
        union |= int(c)
    out: FaultScores = {
        't_fault': t_f, 'fault_types': list(registry.fault_names(union)),
        't_alarm': None, 'detection_delay': None, 'false_alarm': False,
        'false_alarm_time': None, 'detected': [], 'isolated': None,
        'isolated_correctly': None, 'cf_hat_error': None, 'cf_hat_final': None,
        'cf_final': None, 'pre_fault': None, 'post_fault': None, 'paired': None,
        'paired_note': None, 'monitor': alarm is not None}
    if alarm is not None:
        on = np.asarray(alarm['alarm'], float) >= 0.5
        i_a = _first(on)
        if i_a is not None:
            out['t_alarm'] = float(t[i_a])
            acode = np.asarray(alarm['alarm_code'], float)
            out['detected'] = list(registry.fault_names(acode[-1]))
            out['isolated'] = _lowest(acode[i_a])
            if t_f is None or t[i_a] < t_f - 1e-9:
                out['false_alarm'] = True
                out['false_alarm_time'] = float(t[i_a])
                # a latched false alarm hides the detection: the delay is not defined
            else:
                out['detection_delay'] = float(t[i_a]) - t_f
                acting = registry.fault_names(codes[i_a])
                out['isolated_correctly'] = out['isolated'] in acting
        if t_f is not None and 'leakage' in out['fault_types'] and 'cf_hat' in alarm:
            m = t >= t_f + SETTLE
            if m.any():
                cf = np.asarray(truth['cf'], float)
                cfh = np.asarray(alarm['cf_hat'], float)
                out['cf_hat_error'] = float(np.sqrt(np.mean((cfh[m] - cf[m]) ** 2)))
                out['cf_hat_final'] = float(cfh[-1])
                out['cf_final'] = float(cf[-1])
    if e is not None and t_f is not None:
        ea: FloatArray = np.asarray(e, float)
        tm = tracking_metrics(t, ea, t_f)
        pre = (t >= 1.0) & (t < t_f - 1e-9)
        out['pre_fault'] = (tracking_metrics(t[pre], ea[pre])['full'] if pre.any()
                            else tm['pre_fault'])
        out['post_fault'] = tm['post_fault']
        if e_twin is not None:
            out['paired'] = paired.paired_scores(t, ea, e_twin, t_f)
        else:
            out['paired_note'] = paired.NO_TWIN
    return out


def rows(fs: FaultScores | None) -> list[tuple[str, Any]]:
    """(quantity, value) pairs for the per-run tables (eha_analysis.scoring.detail_rows)."""
    if not fs:
        return []
    out: list[tuple[str, Any]] = [
           ('fault types', ','.join(fs['fault_types']) or 'none'),
           ('alarm [s]', fs['t_alarm']), ('detection delay [s]', fs['detection_delay']),
           ('false alarm', fs['false_alarm']), ('isolated as', fs['isolated'] or '-'),
           ('isolated correctly', fs['isolated_correctly'])]
    if fs['cf_hat_error'] is not None:
        out += [('RMS(cf_hat - cf) [m^3/(s Pa^0.5)]', fs['cf_hat_error']),
                ('cf_hat final', fs['cf_hat_final']), ('cf final', fs['cf_final'])]
    for window, stats in (('pre_fault', fs['pre_fault']), ('post_fault', fs['post_fault'])):
        if stats:
            for key, name in (('erms', 'eRMS'), ('emax', 'emax')):
                out.append((f'{name} {window} (from 1 s) [mm]' if window == 'pre_fault'
                            else f'{name} {window} [mm]', stats[key]))
    if fs['t_fault'] is not None and fs['pre_fault']:
        out += paired.rows(fs.get('paired'))
    return out


def _fmt(x: object) -> str:
    if x is None:
        return '-'
    if isinstance(x, bool):
        return 'yes' if x else 'no'
    if isinstance(x, float):
        return 'n/a' if math.isnan(x) else f'{x:.4g}'
    return str(x)


def markdown(scores: list[dict[str, Any]]) -> str:
    """One table: a row per run with a fault or a monitor (label, controller, fault types,
    onset, alarm, delay, false alarm, isolation, cf_hat error, eRMS pre/post, recovery)."""
    head = ('run', 'controller', 'fault', 'onset [s]', 'alarm [s]', 'delay [s]',
            'false alarm', 'isolated as', 'RMS cf_hat err', 'eRMS pre [mm]',
            'eRMS post [mm]', 'degradation', 'recovery [s]')
    lines = ['| ' + ' | '.join(head) + ' |', '|' + '---|' * len(head)]
    if any(s.get('faults') and s['faults'].get('paired_note') for s in scores):
        lines.insert(0, f'{paired.NO_TWIN} (degradation, recovery: -).\n')
    for s in scores:
        fs = s.get('faults')
        if not fs:
            continue
        ps = fs.get('paired')
        rec = None if ps is None else (ps['recovery_time'] if ps['recovered']
                                       else 'not recovered')
        vals = (s['label'], s['controller'], ','.join(fs['fault_types']) or 'none',
                fs['t_fault'], fs['t_alarm'], fs['detection_delay'], fs['false_alarm'],
                fs['isolated'], fs['cf_hat_error'],
                fs['pre_fault']['erms'] if fs['pre_fault'] else None,
                fs['post_fault']['erms'] if fs['post_fault'] else None,
                None if ps is None else ps['degradation'], rec)
        lines.append('| ' + ' | '.join(_fmt(v) for v in vals) + ' |')
    return '\n'.join(lines) + '\n'


class FaultAccumulator:
    """:func:`fault_scores` of samples arriving in pieces in stamp order, in fixed memory.

    ``add(t, truth, alarm, e)`` with the same per-sample dicts as ``fault_scores`` takes
    (alarm / e None when the run has none: then for every piece); ``result()`` returns the
    same dict. Detection, isolation, cf_hat error and the pre/post tracking are running
    values (sums to about 1e-15 relative of fault_scores', see metrics.RunningStats). The
    recovery time keeps the last 2 s before the onset and a moving window of e; its moving
    RMS sums the window directly instead of differencing one cumulative sum (the same to
    rounding). It needs the sample period (the median step) before the onset: if the whole
    run's median step gives another window, ``result`` raises
    :class:`eha_analysis.series.NotStreamable`.
    """

    def __init__(self) -> None:
        self._rs = RunningStats
        self.tracking = TrackingAccumulator()
        self.pre_from_1s = RunningStats()
        self.t_f: float | None = None
        self.code_f = None
        self.union = 0
        self.t_a: float | None = None
        self.acode_a: float | None = None
        self.code_a: float | None = None
        # (acode, cf_hat, cf) of the last sample
        self.last: tuple[float, float | None, float] | None = None
        self.cf_err = RunningStats()
        self.monitor: bool | None = None
        self.has_e: bool | None = None
        self.steps = SampleSteps()
        self.n = 0
        # last 2 s of (t, e) before the onset
        self._pre: tuple[FloatArray, FloatArray] = (np.empty(0), np.empty(0))
        self._win: int | None = None  # moving-RMS window length [samples]
        self._tail: FloatArray = np.empty(0)  # the last win - 1 values of e^2
        self.level: float | None = None
        self.band: float | None = None
        self._outside_last = False    # the last sample seen is outside the band
        self._t_after: float | None = None  # t of the sample after the last outside one
        self._any_outside = False
        self._post = 0

    def add(self, t: FloatArray, truth: Mapping[str, npt.ArrayLike],
            alarm: Mapping[str, npt.ArrayLike] | None = None,
            e: npt.ArrayLike | None = None) -> None:
        t = np.asarray(t, float)
        if t.size == 0:
            return
        self.monitor = alarm is not None
        self.has_e = e is not None
        # median step (over the run's t, as np.diff + np.median of fault_scores)
        if not self.steps.add(t):
            raise NotStreamable('too many different sample steps')
        self.n += t.size
        active = np.asarray(truth['fault_active'], float) >= 0.5
        codes = np.asarray(truth.get('fault_code', active.astype(float)), float)
        if active.any():
            for c in np.unique(np.round(codes[active])).astype(int):
                self.union |= int(c)
        i_f = None
        if self.t_f is None and active.any():
            i_f = int(np.nonzero(active)[0][0])
            self.t_f = float(t[i_f])
        if alarm is not None:
            on = np.asarray(alarm['alarm'], float) >= 0.5
            acode = np.asarray(alarm['alarm_code'], float)
            if self.t_a is None and on.any():
                i_a = int(np.nonzero(on)[0][0])
                self.t_a, self.acode_a, self.code_a = float(t[i_a]), acode[i_a], codes[i_a]
            cfh = np.asarray(alarm['cf_hat'], float) if 'cf_hat' in alarm else None
            cf = np.asarray(truth['cf'], float)
            self.last = (acode[-1], cfh[-1] if cfh is not None else None, cf[-1])
            if self.t_f is not None and cfh is not None:
                m = t >= self.t_f + SETTLE
                self.cf_err.add(cfh[m] - cf[m])
        if e is not None:
            self._tracking(t, np.asarray(e, float), i_f)

    def _tracking(self, t: FloatArray, e: FloatArray, i_f: int | None) -> None:
        t_f = self.t_f
        self.tracking.add(t, e, t_f)
        if t_f is None:
            self.pre_from_1s.add(e[t >= 1.0] * 1e3)
        else:
            pre = (t >= 1.0) & (t < t_f - 1e-9)
            self.pre_from_1s.add(e[pre] * 1e3)
        # recovery: the pre-fault level from the last 2 s before the onset
        if t_f is None or i_f is not None:
            pt, pe = (np.concatenate((self._pre[0], t)), np.concatenate((self._pre[1], e)))
            keep = pt >= min(pt[-1], t_f if t_f is not None else pt[-1]) - 2.5
            self._pre = (pt[keep], pe[keep])
        if i_f is not None:
            self._onset()
        if self._win is None or t_f is None or self.band is None:
            ee = e * e
            self._tail = np.concatenate((self._tail, ee))[-4096:]
            return
        ee = np.concatenate((self._tail, e * e))
        n = self._win
        k = ee.size - e.size                    # values before this piece
        c = np.concatenate(([0.0], np.cumsum(ee)))
        idx = np.arange(k, ee.size)
        lo = np.maximum(0, idx - n + 1)
        m = np.sqrt((c[idx + 1] - c[lo]) / (idx + 1 - lo))
        outside = (t >= t_f - 1e-9) & (m > self.band)
        self._post += int((t >= t_f - 1e-9).sum())
        if outside.any():
            last = int(np.nonzero(outside)[0][-1])
            self._any_outside = True
            self._outside_last = last == t.size - 1
            self._t_after = float(t[last + 1]) if last + 1 < t.size else None
        elif self._outside_last:
            self._outside_last = False
            self._t_after = float(t[0])
        self._tail = ee[-(n - 1):] if n > 1 else ee[:0]

    def _window(self) -> int | None:
        med = self.steps.median()
        return None if med is None else max(1, int(round(RECOVERY_WINDOW / float(med))))

    def _onset(self) -> None:
        t_f = self.t_f
        assert t_f is not None
        pt, pe = self._pre
        pre = (pt >= max(1.0, t_f - 2.0)) & (pt < t_f - 1e-9)
        if pre.any():
            level = float(np.sqrt(np.mean(pe[pre] ** 2)))
        else:
            ms = self.tracking.windows['pre_fault'].mean_square()
            level = float(np.sqrt(ms)) * 1e-3 if self.tracking.windows['pre_fault'].n else 0.0
        self.level = level
        self.band = max(RECOVERY_FACTOR * level, RECOVERY_FLOOR)
        self._win = self._window() or 1
        self._pre = (np.empty(0), np.empty(0))

    def result(self) -> FaultScores:
        t_f = self.t_f
        out: FaultScores = {
            't_fault': t_f, 'fault_types': list(registry.fault_names(self.union)),
            't_alarm': None, 'detection_delay': None, 'false_alarm': False,
            'false_alarm_time': None, 'detected': [], 'isolated': None,
            'isolated_correctly': None, 'cf_hat_error': None, 'cf_hat_final': None,
            'cf_final': None, 'pre_fault': None, 'post_fault': None,
            'paired': None, 'paired_note': None, 'monitor': bool(self.monitor)}
        if self.monitor:
            assert self.last is not None        # set by every add with a monitor
            if self.t_a is not None:
                assert self.acode_a is not None
                out['t_alarm'] = self.t_a
                out['detected'] = list(registry.fault_names(self.last[0]))
                out['isolated'] = _lowest(self.acode_a)
                if t_f is None or self.t_a < t_f - 1e-9:
                    out['false_alarm'] = True
                    out['false_alarm_time'] = self.t_a
                else:
                    out['detection_delay'] = self.t_a - t_f
                    out['isolated_correctly'] = out['isolated'] in registry.fault_names(
                        self.code_a or 0.0)
            if t_f is not None and 'leakage' in out['fault_types'] and \
                    self.last[1] is not None and self.cf_err.n:
                out['cf_hat_error'] = float(np.sqrt(self.cf_err.mean_square()))
                out['cf_hat_final'] = float(self.last[1])
                out['cf_final'] = float(self.last[2])
        if self.has_e and t_f is not None:
            if self.n < 2 or self._win is None or self._win > 4097:
                    raise NotStreamable('recovery time of a run this short or this fast')
            tm = self.tracking.result(t_f)
            out['pre_fault'] = self.pre_from_1s.result() if self.pre_from_1s.n \
                else tm['pre_fault']
            out['post_fault'] = tm['post_fault']
            if self._win is not None and self._window() != self._win:
                    raise NotStreamable('the sample step after the onset differs from before')
            if not self._post:
                rt = None
            elif not self._any_outside:
                rt = 0.0
            elif self._outside_last:
                rt = None
            else:
                assert self._t_after is not None    # a sample followed the last outside one
                rt = float(self._t_after - t_f)
            self.recovery_time = rt          # the former definition, not reported
            out['paired_note'] = paired.NO_TWIN
        return out
