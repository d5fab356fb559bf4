"""Tracking metrics in mm (architecture.md section 3, paper-notes section 4)."""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

#: {'erms', 'ea', 'emax'} [mm] of one window
Stats = dict[str, float]
#: {window: Stats}: 'full', 'from_1s' and with a fault 'pre_fault', 'post_fault'
Windows = dict[str, Stats]


def rms(x: npt.ArrayLike) -> float:
    x = np.asarray(x, dtype=float)
    return float(np.sqrt(np.mean(x * x))) if x.size else float('nan')


def _stats(e_mm: npt.NDArray[np.float64]) -> Stats:
    if e_mm.size == 0:
        return {'erms': float('nan'), 'ea': float('nan'), 'emax': float('nan')}
    a = np.abs(e_mm)
    return {'erms': rms(e_mm), 'ea': float(np.mean(a)), 'emax': float(np.max(a))}


def tracking_metrics(t: npt.ArrayLike, e: npt.ArrayLike,
                     t_fault: float | None = None) -> Windows:
    """eRMS, ea = mean|e|, emax = max|e| in mm of e [m] sampled at t [s], per window:
    full, from_1s (t >= 1 s), and when t_fault is given pre_fault (t < t_fault) and
    post_fault (t >= t_fault)."""
    t = np.asarray(t, dtype=float)
    e = np.asarray(e, dtype=float) * 1e3
    if t.shape != e.shape:
        raise ValueError('t and e must have the same shape')
    out: Windows = {'full': _stats(e), 'from_1s': _stats(e[t >= 1.0 - 1e-9])}
    if t_fault is not None:
        out['pre_fault'] = _stats(e[t < t_fault - 1e-9])
        out['post_fault'] = _stats(e[t >= t_fault - 1e-9])
    return out


class RunningStats:
    """:func:`_stats` of a series seen in pieces, in fixed memory: count, sum(e^2), sum|e|
    (each piece summed by numpy, the pieces added with Neumaier's compensation), max|e|.

    Equal to ``_stats`` of the concatenation to about 1e-15 relative (numpy sums pairwise
    over the whole array; the order of the additions differs, nothing else)."""

    __slots__ = ('n', '_sq', '_sq_c', '_abs', '_abs_c', 'max')

    def __init__(self) -> None:
        self.n = 0
        self._sq = self._sq_c = self._abs = self._abs_c = 0.0
        self.max: float = -np.inf

    @staticmethod
    def _add(total: float, comp: float, x: float) -> tuple[float, float]:
        s = total + x
        comp += (total - s) + x if abs(total) >= abs(x) else (x - s) + total
        return s, comp

    def add(self, e_mm: npt.NDArray[np.float64]) -> None:
        """Add the values ``e_mm`` (array, mm)."""
        if e_mm.size == 0:
            return
        a = np.abs(e_mm)
        self.n += e_mm.size
        self._sq, self._sq_c = self._add(self._sq, self._sq_c, float(np.sum(e_mm * e_mm)))
        self._abs, self._abs_c = self._add(self._abs, self._abs_c, float(np.sum(a)))
        m = float(np.max(a))
        if m > self.max:
            self.max = m

    def mean_square(self) -> float:
        return (self._sq + self._sq_c) / self.n if self.n else float('nan')

    def result(self) -> Stats:
        """{'erms', 'ea', 'emax'} as :func:`_stats` gives them."""
        if self.n == 0:
            return {'erms': float('nan'), 'ea': float('nan'), 'emax': float('nan')}
        return {'erms': float(np.sqrt(self.mean_square())),
                'ea': float((self._abs + self._abs_c) / self.n), 'emax': self.max}


class TrackingAccumulator:
    """:func:`tracking_metrics` of (t, e) arriving in pieces in time order, while the fault
    onset is learnt during the run: ``add(t, e, t_fault)`` with the onset known so far (None:
    not yet, so every sample given is before it); ``result(t_fault)`` at the end."""

    def __init__(self) -> None:
        self.windows = {w: RunningStats() for w in ('full', 'from_1s', 'pre_fault',
                                                     'post_fault')}

    def add(self, t: npt.NDArray[np.float64], e: npt.ArrayLike,
            t_fault: float | None = None) -> None:
        e = np.asarray(e, dtype=float) * 1e3
        w = self.windows
        w['full'].add(e)
        w['from_1s'].add(e[t >= 1.0 - 1e-9])
        if t_fault is None:
            w['pre_fault'].add(e)
        else:
            w['pre_fault'].add(e[t < t_fault - 1e-9])
            w['post_fault'].add(e[t >= t_fault - 1e-9])

    def result(self, t_fault: float | None = None) -> Windows:
        out: Windows = {'full': self.windows['full'].result(),
               'from_1s': self.windows['from_1s'].result()}
        if t_fault is not None:
            out['pre_fault'] = self.windows['pre_fault'].result()
            out['post_fault'] = self.windows['post_fault'].result()
        return out
