"""The paired fault metrics of :mod:`eha_analysis.paired` of a run and its twin arriving in
pieces (:class:`PairedStream`, ``eha score --twin`` of long runs): the same numbers in memory
independent of the runs' length, the twin's noise floor an exact percentile found from a
spill file (:class:`_Spill`) instead of holding every sample.
"""

from __future__ import annotations

import math
import tempfile
from collections.abc import Iterator

import numpy as np
import numpy.typing as npt

from eha_analysis import paired as P
from eha_analysis.series import FloatArray, SampleSteps

#: samples held in memory by :class:`PairedStream`: a run up to this long is scored by
#: :func:`paired_scores` itself (bit for bit); a longer one in pieces of this many
IN_MEMORY = 1 << 18



def _percentile_ranks(n: int) -> tuple[int, int, np.float64]:
    """(lower rank, upper rank, weight) of np.percentile(x, paired.QUANTILE) of n values
    ('linear': numpy's virtual index, its floor and the next, clipped as numpy clips)."""
    vi = np.float64(n - 1) * np.true_divide(P.QUANTILE, 100)
    if vi >= n - 1:                         # numpy: both the last, weight vi - (-1)
        return n - 1, n - 1, np.float64(vi + 1)
    lo = math.floor(vi)
    return lo, lo + 1, np.float64(vi - lo)



def _lerp(a: float, b: float, g: np.float64) -> float:
    """numpy's interpolation between the order statistics a and b with weight g."""
    a64, b64 = np.float64(a), np.float64(b)
    diff = b64 - a64
    with np.errstate(invalid='ignore'):
        r = a64 + diff * g
        if g >= 0.5:
            r = b64 - diff * (1 - g)
    return float(r)



def _order_keys(x: FloatArray) -> npt.NDArray[np.uint64]:
    """uint64 keys of float64 x that sort as the floats do (negatives reversed)."""
    bits = np.ascontiguousarray(x, np.float64).view(np.uint64)
    neg = (bits >> np.uint64(63)).astype(bool)
    return np.where(neg, ~bits, bits | np.uint64(1 << 63))



class _Spill:
    """Rows of float64 columns written to an unlinked temporary file and read back in
    pieces: memory independent of the number of rows (the file holds them)."""

    def __init__(self, ncols: int) -> None:
        self.ncols = ncols
        self.n = 0
        self._f = tempfile.TemporaryFile()

    def add(self, *cols: FloatArray) -> None:
        np.column_stack(cols).astype(np.float64).tofile(self._f)
        self.n += len(cols[0])

    def pieces(self, size: int) -> Iterator[tuple[int, FloatArray]]:
        """(start row, (n, ncols) array) of every piece of ``size`` rows, in order."""
        self._f.flush()
        self._f.seek(0)
        start = 0
        while start < self.n:
            rows = np.fromfile(self._f, np.float64, count=min(size, self.n - start)
                               * self.ncols).reshape(-1, self.ncols)
            yield start, rows
            start += rows.shape[0]

    def close(self) -> None:
        self._f.close()



def _kth(spill: _Spill, col: int, k: int, piece: int) -> float:
    """The k-th smallest (0-based) value of column ``col`` of ``spill``: the keys'
    histogram 16 bits at a time, then the values of the one bucket left (few), in memory
    bounded by 65536 counts and ``piece`` rows."""
    prefix, shift, below = np.uint64(0), 64, 0
    while True:
        shift -= 16
        counts = np.zeros(1 << 16, np.int64)
        for _s, rows in spill.pieces(piece):
            keys = _order_keys(rows[:, col])
            if shift < 48:
                keys = keys[(keys >> np.uint64(shift + 16)) == prefix]
            counts += np.bincount(((keys >> np.uint64(shift)) & np.uint64(0xFFFF))
                                  .astype(np.int64), minlength=1 << 16)
        cum = np.cumsum(counts)
        bucket = int(np.searchsorted(cum, k - below, side='right'))
        below += int(cum[bucket - 1]) if bucket else 0
        prefix = (prefix << np.uint64(16)) | np.uint64(bucket)
        if int(counts[bucket]) <= piece or shift == 0:
            break
    if shift == 0:                          # one key: every value of the bucket is equal
        for _s, rows in spill.pieces(piece):
            x = rows[:, col]
            hit = np.nonzero(_order_keys(x) == prefix)[0]
            if hit.size:
                return float(x[hit[0]])
    parts = []
    for _s, rows in spill.pieces(piece):
        x = rows[:, col]
        keys = _order_keys(x)
        parts.append(x[(keys >> np.uint64(shift)) == prefix])
    vals = np.concatenate(parts)
    return float(np.partition(vals, k - below)[k - below])



class PairedStream:
    """:func:`paired_scores` of (t, e, e_twin) arriving in pieces in time order, in memory
    independent of the run's length: ``add(t, e, e_twin)`` per piece, ``result(t_onset)``.

    The samples go to an unlinked temporary file (24 bytes each). Up to :data:`IN_MEMORY`
    samples, ``result`` reads them back and calls :func:`paired_scores` (bit for bit). A
    longer run is scored in pieces: the moving RMS from the same sequential cumulative sums
    (``np.cumsum`` carried across pieces: the same values), the median step and the
    95th percentile exactly (order statistics by histogram passes over the file, numpy's
    interpolation), maxima and times exactly; only the RMS values over the window
    (degradation, erms_post, erms_twin_post) add each piece's sum with Neumaier's
    compensation instead of numpy's pairwise sum of the whole array: equal to about
    1e-15 relative."""

    def __init__(self, piece: int | None = None) -> None:
        self.piece = int(piece if piece is not None else IN_MEMORY)
        self._spill = _Spill(3)
        self._steps = SampleSteps()

    def add(self, t: npt.ArrayLike, e: npt.ArrayLike, e_twin: npt.ArrayLike) -> None:
        ta, ea, eb = P.as_arrays(t, e, e_twin)
        if ta.size == 0:
            return
        if not self._steps.add(ta):
            raise ValueError('paired metrics: too many different sample steps to stream')
        self._spill.add(ta, ea, eb)

    @property
    def n(self) -> int:
        return self._spill.n

    def close(self) -> None:
        """Drop the samples (the temporary file) without a result."""
        self._spill.close()

    def result(self, t_onset: float | None, t_end: float | None = None) -> P.PairedScores:
        try:
            if self.n <= self.piece:
                rows = np.concatenate([r for _s, r in self._spill.pieces(self.piece)]) \
                    if self.n else np.empty((0, 3))
                return P.paired_scores(rows[:, 0], rows[:, 1], rows[:, 2], t_onset, t_end)
            return self._pieces(t_onset, t_end)
        finally:
            self._spill.close()

    def _pieces(self, t_onset: float | None, t_end: float | None) -> P.PairedScores:
        if t_onset is None or not math.isfinite(float(t_onset)):
            raise ValueError(f'paired metrics: the onset must be a finite time, got '
                             f'{t_onset!r}')
        t0 = float(t_onset)
        med = np.float64(self._steps.median())
        n = max(1, int(round(P.WINDOW / float(med))))
        win = _Spill(3)                 # (t, moving RMS of e_twin, of e - e_twin) over W
        sums = {'e': [0.0, 0.0], 'tw': [0.0, 0.0]}

        def neumaier(acc: list[float], x: float) -> None:
            s = acc[0] + x
            acc[1] += (acc[0] - s) + x if abs(acc[0]) >= abs(x) else (x - s) + acc[0]
            acc[0] = s
        # c history, last
        carry: dict[str, tuple[FloatArray, float]] = {'tw': (np.zeros(1), 0.0),
                                                     'd': (np.zeros(1), 0.0)}
        peak, nw = -math.inf, 0
        t_endw: float | None = None
        for start, rows in self._spill.pieces(self.piece):
            t, e, et = rows[:, 0], rows[:, 1], rows[:, 2]
            d = np.where(np.isfinite(e), e - et, np.inf)
            m: dict[str, FloatArray] = {}
            for key, x in (('tw', et), ('d', d)):
                hist, last = carry[key]
                cc = np.cumsum(np.concatenate(([last], x * x)))      # c[start .. end]
                c = np.concatenate((hist[:-1], cc))   # c[start - len(hist) + 1 .. end]
                base = start - (hist.size - 1)          # the c index of c[0]
                idx = np.arange(start, start + x.size)
                lo = np.maximum(0, idx - n + 1)
                with np.errstate(invalid='ignore'):
                    mm = np.sqrt(np.maximum(c[idx + 1 - base] - c[lo - base], 0.0)
                                 / (idx + 1 - lo))
                m[key] = np.where(np.isnan(mm), np.inf, mm)
                keep = c[-n:] if c.size >= n else c
                carry[key] = (keep.copy(), float(cc[-1]))
            w = t >= t0 - 1e-9
            if t_end is not None:
                w &= t <= float(t_end) + 1e-9
            if w.any():
                ew, tw = e[w], et[w]
                neumaier(sums['e'], float(np.sum(ew * ew)))
                neumaier(sums['tw'], float(np.sum(tw * tw)))
                dd = np.abs(ew - tw)
                peak = max(peak, float(np.max(np.where(np.isfinite(dd), dd, np.inf))))
                nw += int(w.sum())
                t_endw = float(t[w][-1])
                win.add(t[w], m['tw'][w], m['d'][w])
        try:
            return self._window_scores(win, t0, nw, t_endw, sums, peak)
        finally:
            win.close()

    def _window_scores(self, win: _Spill, t0: float, nw: int, t_endw: float | None,
                       sums: dict[str, list[float]], peak: float) -> P.PairedScores:
        def rms(acc: list[float]) -> float:
            return math.sqrt((acc[0] + acc[1]) / nw) if nw else math.nan
        a, b = rms(sums['e']), rms(sums['tw'])
        if not math.isfinite(a):
            degr = math.inf if nw else math.nan
        elif b == 0.0:
            degr = 1.0 if a == 0.0 else math.inf
        else:
            degr = a / b
        rt: float | None
        if not nw:
            floor, band, rt = 0.0, P.BAND_MIN, None
        else:
            k_lo, k_hi, g = _percentile_ranks(nw)
            floor = _lerp(_kth(win, 1, k_lo, self.piece), _kth(win, 1, k_hi, self.piece), g)
            band = max(P.BAND_FACTOR * floor, P.BAND_MIN)
            last: int | None = None
            t_after: float | None = None
            t_lastw: float | None = None
            pending = False             # the previous piece ended outside the band
            for start, rows in win.pieces(self.piece):
                t, m = rows[:, 0], rows[:, 2]
                if pending:
                    t_after, pending = float(t[0]), False
                out = ~(m <= band)
                if out.any():
                    j = int(np.nonzero(out)[0][-1])
                    last = start + j
                    if j + 1 < t.size:
                        t_after = float(t[j + 1])
                    else:
                        pending = True
                t_lastw = float(t[-1])
            if last is None:
                rt = 0.0
            elif last >= nw - 1:
                rt = None
            else:
                # a sample of W follows the last one outside the band
                assert t_lastw is not None and t_after is not None
                rt = None if t_lastw - t_after < P.HOLD - 1e-9 else float(t_after - t0)
        return {'t_onset': t0, 't_end': t_endw,
                'degradation': degr,
                'peak_deviation': (peak if nw else math.nan) * 1e3, 'recovery_time': rt,
                'recovered': rt is not None, 'recovery_band': band * 1e3,
                'noise_floor': floor * 1e3, 'erms_post': a * 1e3,
                'erms_twin_post': b * 1e3}
