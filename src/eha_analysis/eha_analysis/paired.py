"""Paired (counterfactual) fault metrics (docs/faults.md section 4, issue 20 item 1).

A run with a fault is scored against its fault-free twin: the same seed, profile, gains and
trajectory with the fault's severity 0 (``--fault-severity 0``), sampled on the same t_k.
The twin shares every disturbance and noise sample, so e - e_twin is the fault's effect
alone. Pure numpy (no ROS); every error in m, times in s.

With t_f the fault onset and the post-fault window W = [t_f, t_end] (t_end: the last sample
unless given):

- ``degradation`` = RMS(e over W) / RMS(e_twin over W) (1 exactly for the twin itself; inf
  when the twin's error is 0 and the run's is not);
- ``peak_deviation`` = max |e - e_twin| over W [m];
- ``recovery_time``: the noise floor of the twin is the 95th percentile of the moving RMS
  (window ``WINDOW``) of e_twin over W; the band is B = max(BAND_FACTOR x floor, BAND_MIN).
  The recovery time is the time from t_f until the moving RMS of (e - e_twin) stays within
  B to the end of W: 0 if it never leaves the band, None ("not recovered") if it is outside
  at the end of W. The twin scored against itself has e - e_twin = 0: recovery 0 exactly.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import numpy.typing as npt

from eha_analysis.series import FloatArray

#: the paired metrics of :func:`paired_scores` (keys there): floats, None and a flag
PairedScores = dict[str, Any]

WINDOW = 0.1        # s: moving RMS of e - e_twin and of e_twin
BAND_FACTOR = 2.0   # band = this x the twin's noise floor ...
BAND_MIN = 1e-7     # ... and at least 0.1 um
QUANTILE = 95.0     # percentile of the twin's moving RMS error that sets its noise floor
HOLD = 2.0          # s within the band before the end of the window to call it recovered

#: what a run without its twin says in one line (eha score)
NO_TWIN = ('paired fault metrics: no fault-free twin given (record one with '
           '--fault-severity 0 and pass it with --twin): absolute metrics only')


def moving_rms(t: npt.ArrayLike, x: npt.ArrayLike, window: float = WINDOW) -> FloatArray:
    """Trailing moving RMS of x over ``window`` seconds (fewer samples at the start) [x's
    unit]; t uniformly sampled."""
    ta: FloatArray = np.asarray(t, float)
    xa: FloatArray = np.asarray(x, float)
    if xa.size < 2:
        return np.abs(xa)
    n = max(1, int(round(window / float(np.median(np.diff(ta))))))
    c = np.concatenate(([0.0], np.cumsum(xa * xa)))
    idx = np.arange(xa.size)
    lo = np.maximum(0, idx - n + 1)
    with np.errstate(invalid='ignore'):         # inf - inf after a divergence: NaN
        m = np.sqrt(np.maximum(c[idx + 1] - c[lo], 0.0) / (idx + 1 - lo))
    return np.where(np.isnan(m), np.inf, m)


def _rms(x: FloatArray) -> float:
    return float(np.sqrt(np.mean(x * x))) if x.size else math.nan


def as_arrays(t: npt.ArrayLike, e: npt.ArrayLike,
              e_twin: npt.ArrayLike) -> tuple[FloatArray, FloatArray, FloatArray]:
    """t, e, e_twin as float arrays: 1-D of one length, t and e_twin finite (ValueError)."""
    ta: FloatArray = np.asarray(t, float)
    ea: FloatArray = np.asarray(e, float)
    eb: FloatArray = np.asarray(e_twin, float)
    if ta.ndim != 1 or ea.shape != ta.shape or eb.shape != ta.shape:
        raise ValueError(f'paired metrics: t, e and e_twin must be 1-D of one length, got '
                         f'{ta.shape}, {ea.shape}, {eb.shape}')
    if not (np.isfinite(ta).all() and np.isfinite(eb).all()):
        raise ValueError('paired metrics: t and e_twin must be finite')
    return ta, ea, eb


def _check(t: npt.ArrayLike, e: npt.ArrayLike, e_twin: npt.ArrayLike,
           t_onset: float | None) -> tuple[FloatArray, FloatArray, FloatArray, float]:
    ta, ea, eb = as_arrays(t, e, e_twin)
    if t_onset is None or not math.isfinite(float(t_onset)):
        raise ValueError(f'paired metrics: the onset must be a finite time, got {t_onset!r}')
    return ta, ea, eb, float(t_onset)


def degradation(t: npt.ArrayLike, e: npt.ArrayLike, e_twin: npt.ArrayLike,
                t_onset: float | None, t_end: float | None = None) -> float:
    """RMS(e) / RMS(e_twin) over [t_onset, t_end] (module docstring)."""
    ta, ea, eb, t0 = _check(t, e, e_twin, t_onset)
    w = _window(ta, t0, t_end)
    a, b = _rms(ea[w]), _rms(eb[w])
    if not math.isfinite(a):
        return math.inf if w.any() else math.nan
    if b == 0.0:
        return 1.0 if a == 0.0 else math.inf
    return a / b


def _window(t: FloatArray, t0: float, t_end: float | None) -> npt.NDArray[np.bool_]:
    w = t >= t0 - 1e-9
    if t_end is not None:
        w &= t <= float(t_end) + 1e-9
    return w


def noise_band(t: npt.ArrayLike, e_twin: npt.ArrayLike, t_onset: float,
               t_end: float | None = None) -> tuple[float, float]:
    """(noise floor, band) [m] of the twin after the onset (module docstring)."""
    ta: FloatArray = np.asarray(t, float)
    w = _window(ta, float(t_onset), t_end)
    if not w.any():
        return 0.0, BAND_MIN
    floor = float(np.percentile(moving_rms(ta, e_twin)[w], QUANTILE))
    return floor, max(BAND_FACTOR * floor, BAND_MIN)


def recovery_time(t: npt.ArrayLike, e: npt.ArrayLike, e_twin: npt.ArrayLike,
                  t_onset: float | None,
                  t_end: float | None = None) -> tuple[float | None, float]:
    """(time [s] or None for not recovered, band [m]) (module docstring)."""
    ta, ea, eb, t0 = _check(t, e, e_twin, t_onset)
    w = _window(ta, t0, t_end)
    _floor, band = noise_band(ta, eb, t0, t_end)
    if not w.any():
        return None, band
    d = np.where(np.isfinite(ea), ea - eb, np.inf)
    m = moving_rms(ta, d)
    outside = w & ~(m <= band)
    if not outside.any():
        return 0.0, band
    idx = np.nonzero(w)[0]
    last = int(np.nonzero(outside)[0][-1])
    if last >= idx[-1] or ta[idx[-1]] - ta[last + 1] < HOLD - 1e-9:
        return None, band
    return float(ta[last + 1] - t0), band


def paired_scores(t: npt.ArrayLike, e: npt.ArrayLike, e_twin: npt.ArrayLike,
                  t_onset: float | None, t_end: float | None = None) -> PairedScores:
    """The paired metrics of one run against its twin -> JSON-able dict (errors in mm):
    degradation, peak_deviation [mm], recovery_time [s] (None: not recovered), recovery_band
    [mm], noise_floor [mm], erms_post / erms_twin_post [mm], window [t_onset, t_end] [s]."""
    ta, ea, eb, t0 = _check(t, e, e_twin, t_onset)
    w = _window(ta, t0, t_end)
    d = np.abs(ea[w] - eb[w])
    peak = float(np.max(np.where(np.isfinite(d), d, np.inf))) if d.size else math.nan
    rt, band = recovery_time(ta, ea, eb, t0, t_end)
    floor, _ = noise_band(ta, eb, t0, t_end)
    return {'t_onset': t0, 't_end': float(ta[w][-1]) if w.any() else None,
            'degradation': degradation(ta, ea, eb, t0, t_end),
            'peak_deviation': peak * 1e3, 'recovery_time': rt,
            'recovered': rt is not None, 'recovery_band': band * 1e3,
            'noise_floor': floor * 1e3, 'erms_post': _rms(ea[w]) * 1e3,
            'erms_twin_post': _rms(eb[w]) * 1e3}


def rows(ps: PairedScores | None) -> list[tuple[str, Any]]:
    """(quantity, value) pairs for the per-run tables; one line when there is no twin."""
    if ps is None:
        return [('paired', NO_TWIN)]
    return [('degradation (post-fault eRMS / twin)', ps['degradation']),
            ('peak deviation from twin [mm]', ps['peak_deviation']),
            ('recovery band [mm]', ps['recovery_band']),
            ('recovery time [s]', ps['recovery_time'] if ps['recovery_time'] is not None
             else 'not recovered')]
