"""Tracking metrics in mm (architecture.md section 3, paper-notes section 4)."""

import numpy as np


def rms(x):
    x = np.asarray(x, dtype=float)
    return float(np.sqrt(np.mean(x * x))) if x.size else float('nan')


def _stats(e_mm):
    if e_mm.size == 0:
        return {'erms': float('nan'), 'ea': float('nan'), 'emax': float('nan')}
    a = np.abs(e_mm)
    return {'erms': rms(e_mm), 'ea': float(np.mean(a)), 'emax': float(np.max(a))}


def tracking_metrics(t, e, t_fault=None):
    """eRMS, ea = mean|e|, emax = max|e| in mm of e [m] sampled at t [s], per window:
    full, from_1s (t >= 1 s), and when t_fault is given pre_fault (t < t_fault) and
    post_fault (t >= t_fault)."""
    t = np.asarray(t, dtype=float)
    e = np.asarray(e, dtype=float) * 1e3
    if t.shape != e.shape:
        raise ValueError('t and e must have the same shape')
    out = {'full': _stats(e), 'from_1s': _stats(e[t >= 1.0 - 1e-9])}
    if t_fault is not None:
        out['pre_fault'] = _stats(e[t < t_fault - 1e-9])
        out['post_fault'] = _stats(e[t >= t_fault - 1e-9])
    return out
