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

import numpy as np

WINDOW = 0.1        # s: moving RMS of e - e_twin and of e_twin
BAND_FACTOR = 2.0   # band = this x the twin's noise floor ...
BAND_MIN = 1e-7     # ... and at least 0.1 um
QUANTILE = 95.0     # percentile of the twin's moving RMS error that sets its noise floor
HOLD = 2.0          # s within the band before the end of the window to call it recovered

#: what a run without its twin says in one line (eha score)
NO_TWIN = ('paired fault metrics: no fault-free twin given (record one with '
           '--fault-severity 0 and pass it with --twin): absolute metrics only')


def moving_rms(t, x, window=WINDOW):
    """Trailing moving RMS of x over ``window`` seconds (fewer samples at the start) [x's
    unit]; t uniformly sampled."""
    t = np.asarray(t, float)
    x = np.asarray(x, float)
    if x.size < 2:
        return np.abs(x)
    n = max(1, int(round(window / float(np.median(np.diff(t))))))
    c = np.concatenate(([0.0], np.cumsum(x * x)))
    idx = np.arange(x.size)
    lo = np.maximum(0, idx - n + 1)
    with np.errstate(invalid='ignore'):         # inf - inf after a divergence: NaN
        m = np.sqrt(np.maximum(c[idx + 1] - c[lo], 0.0) / (idx + 1 - lo))
    return np.where(np.isnan(m), np.inf, m)


def _rms(x):
    return float(np.sqrt(np.mean(x * x))) if x.size else math.nan


def as_arrays(t, e, e_twin):
    """t, e, e_twin as float arrays: 1-D of one length, t and e_twin finite (ValueError)."""
    t = np.asarray(t, float)
    e = np.asarray(e, float)
    e_twin = np.asarray(e_twin, float)
    if t.ndim != 1 or e.shape != t.shape or e_twin.shape != t.shape:
        raise ValueError(f'paired metrics: t, e and e_twin must be 1-D of one length, got '
                         f'{t.shape}, {e.shape}, {e_twin.shape}')
    if not (np.isfinite(t).all() and np.isfinite(e_twin).all()):
        raise ValueError('paired metrics: t and e_twin must be finite')
    return t, e, e_twin


def _check(t, e, e_twin, t_onset):
    t, e, e_twin = as_arrays(t, e, e_twin)
    if t_onset is None or not math.isfinite(float(t_onset)):
        raise ValueError(f'paired metrics: the onset must be a finite time, got {t_onset!r}')
    return t, e, e_twin, float(t_onset)


def degradation(t, e, e_twin, t_onset, t_end=None):
    """RMS(e) / RMS(e_twin) over [t_onset, t_end] (module docstring)."""
    t, e, e_twin, t0 = _check(t, e, e_twin, t_onset)
    w = _window(t, t0, t_end)
    a, b = _rms(e[w]), _rms(e_twin[w])
    if not math.isfinite(a):
        return math.inf if w.any() else math.nan
    if b == 0.0:
        return 1.0 if a == 0.0 else math.inf
    return a / b


def _window(t, t0, t_end):
    w = t >= t0 - 1e-9
    if t_end is not None:
        w &= t <= float(t_end) + 1e-9
    return w


def noise_band(t, e_twin, t_onset, t_end=None):
    """(noise floor, band) [m] of the twin after the onset (module docstring)."""
    t = np.asarray(t, float)
    w = _window(t, float(t_onset), t_end)
    if not w.any():
        return 0.0, BAND_MIN
    floor = float(np.percentile(moving_rms(t, e_twin)[w], QUANTILE))
    return floor, max(BAND_FACTOR * floor, BAND_MIN)


def recovery_time(t, e, e_twin, t_onset, t_end=None):
    """(time [s] or None for not recovered, band [m]) (module docstring)."""
    t, e, e_twin, t0 = _check(t, e, e_twin, t_onset)
    w = _window(t, t0, t_end)
    _floor, band = noise_band(t, e_twin, t0, t_end)
    if not w.any():
        return None, band
    d = np.where(np.isfinite(e), e - e_twin, np.inf)
    m = moving_rms(t, d)
    outside = w & ~(m <= band)
    if not outside.any():
        return 0.0, band
    idx = np.nonzero(w)[0]
    last = int(np.nonzero(outside)[0][-1])
    if last >= idx[-1] or t[idx[-1]] - t[last + 1] < HOLD - 1e-9:
        return None, band
    return float(t[last + 1] - t0), band


def paired_scores(t, e, e_twin, t_onset, t_end=None):
    """The paired metrics of one run against its twin -> JSON-able dict (errors in mm):
    degradation, peak_deviation [mm], recovery_time [s] (None: not recovered), recovery_band
    [mm], noise_floor [mm], erms_post / erms_twin_post [mm], window [t_onset, t_end] [s]."""
    t, e, e_twin, t0 = _check(t, e, e_twin, t_onset)
    w = _window(t, t0, t_end)
    d = np.abs(e[w] - e_twin[w])
    peak = float(np.max(np.where(np.isfinite(d), d, np.inf))) if d.size else math.nan
    rt, band = recovery_time(t, e, e_twin, t0, t_end)
    floor, _ = noise_band(t, e_twin, t0, t_end)
    return {'t_onset': t0, 't_end': float(t[w][-1]) if w.any() else None,
            'degradation': degradation(t, e, e_twin, t0, t_end),
            'peak_deviation': peak * 1e3, 'recovery_time': rt,
            'recovered': rt is not None, 'recovery_band': band * 1e3,
            'noise_floor': floor * 1e3, 'erms_post': _rms(e[w]) * 1e3,
            'erms_twin_post': _rms(e_twin[w]) * 1e3}


def rows(ps):
    """(quantity, value) pairs for the per-run tables; one line when there is no twin."""
    if ps is None:
        return [('paired', NO_TWIN)]
    return [('degradation (post-fault eRMS / twin)', ps['degradation']),
            ('peak deviation from twin [mm]', ps['peak_deviation']),
            ('recovery band [mm]', ps['recovery_band']),
            ('recovery time [s]', ps['recovery_time'] if ps['recovery_time'] is not None
             else 'not recovered')]
