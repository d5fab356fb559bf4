"""Series on the plant's stamps t_k: joined on header.stamp in memory (:func:`join`) and in
pieces (:class:`StreamJoin`), and the min/max envelope of a series arriving in pieces
(:class:`Envelope`). A series is a dict of equal-length arrays with ``'t'`` [s].
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np
import numpy.typing as npt

#: float64 samples [SI units]
FloatArray = npt.NDArray[np.float64]
#: indices into a series
IndexArray = npt.NDArray[np.intp]
#: stamps [ns]
StampArray = npt.NDArray[np.int64]
#: a series: {'t': stamps [s], field: values}, equal-length arrays
Series = dict[str, FloatArray]


class NotStreamable(Exception):
    """This bag cannot be streamed with ``load_bag``'s exact semantics (use ``load_bag``):
    raised by the readers in pieces (eha_analysis.stream) and by :class:`StreamJoin`."""

def stamps_ns(t: npt.ArrayLike) -> StampArray:
    """header.stamp [ns] of t [s], as :func:`join` matches them."""
    return np.round(np.asarray(t) * 1e9).astype(np.int64)



def join(a: Mapping[str, FloatArray], b: Mapping[str, FloatArray],
         *fields_b: str) -> tuple[IndexArray, list[FloatArray]]:
    """Values of ``fields_b`` of series b at the samples of series a (matched on t_k)."""
    ka, kb = stamps_ns(a['t']), stamps_ns(b['t'])
    _, ia, ib = np.intersect1d(ka, kb, assume_unique=False, return_indices=True)
    return ia, [b[f][ib] for f in fields_b]



class StreamJoin:
    """:func:`join` of n series that arrive in pieces: the samples whose
    stamp every series has, in stamp order, each series' columns at them.

    Every series' stamps must increase strictly (as a recorded run's do); otherwise
    :class:`NotStreamable`. Held: per series, the samples that may still find their partners
    (those past the last stamp another series has shown); at most ``limit`` of them, else
    :class:`NotStreamable` (one series lagging by more than that)."""

    def __init__(self, n: int, limit: int = 400_000) -> None:
        self.n = n
        self.limit = limit
        self._keys: list[StampArray] = [np.empty(0, np.int64) for _ in range(n)]
        self._cols: list[Series | None] = [None] * n
        self._last: list[int | None] = [None] * n

    def add(self, i: int, t: npt.ArrayLike, cols: Mapping[str, FloatArray]) -> None:
        """Series i's next samples: stamps t [s], cols {name: array}."""
        keys = stamps_ns(t)
        if keys.size == 0:
            return
        if (keys.size > 1 and (np.diff(keys) <= 0).any()) or \
                (self._last[i] is not None and keys[0] <= self._last[i]):
            raise NotStreamable('stamps not strictly increasing')
        self._last[i] = int(keys[-1])
        held = self._cols[i]
        if held is None or self._keys[i].size == 0:
            self._keys[i], self._cols[i] = keys, dict(cols)
        else:
            self._keys[i] = np.concatenate((self._keys[i], keys))
            self._cols[i] = {k: np.concatenate((held[k], v)) for k, v in cols.items()}
        if self._keys[i].size > self.limit:
            raise NotStreamable('a series lags the others too far')

    def pop(self) -> tuple[StampArray, list[Series] | None]:
        """(stamps [ns], [cols of series i at them]) matched so far (may be empty)."""
        cols = self._held()
        if cols is None:
            return np.empty(0, np.int64), None
        fast = self._prefix(cols)
        if fast is not None:
            return fast
        last = [x for x in self._last if x is not None]     # every series has shown a piece
        common = self._keys[0]
        for k in self._keys[1:]:
            common = np.intersect1d(common, k, assume_unique=True)
        out = []
        for i in range(self.n):
            keys = self._keys[i]
            hit = np.isin(keys, common, assume_unique=True)
            out.append({k: v[hit] for k, v in cols[i].items()})
            # keep what may still match: past every other series' last stamp, or held by
            # every other series that has already passed it
            keep = ~hit
            for j in range(self.n):
                if j != i:
                    keep &= (keys > last[j]) | np.isin(keys, self._keys[j],
                                                             assume_unique=True)
            self._keys[i] = keys[keep]
            self._cols[i] = {k: v[keep] for k, v in cols[i].items()}
        return common, out

    def _held(self) -> list[Series] | None:
        """The columns held of every series; None until every series has shown a piece."""
        cols = self._cols
        if any(c is None for c in cols):
            return None
        return [c for c in cols if c is not None]


    def _prefix(self, cols_held: list[Series]) -> tuple[StampArray, list[Series]] | None:
        """pop() where the series held agree on their first m stamps (m: the shortest) and
        at most one holds more (the case of a recorded run: every topic stamped alike):
        the same result without the set operations; None otherwise."""
        keys = self._keys
        last = [x for x in self._last if x is not None]     # every series has shown a piece
        m = min(k.size for k in keys)
        longer = [i for i, k in enumerate(keys) if k.size > m]
        if len(longer) > 1:
            return None
        k0 = keys[longer[0] if longer else 0][:m]
        if any(not np.array_equal(k[:m], k0) for k in keys):
            return None
        out = [{c: v[:m] for c, v in cols.items()} for cols in cols_held]
        for i in range(self.n):
            if i in longer:
                rest = keys[i][m:]
                keep = np.ones(rest.size, bool)
                for j in range(self.n):
                    if j != i:     # as pop: past every other series' last stamp (none holds it)
                        keep &= rest > last[j]
                self._keys[i] = rest[keep]
                self._cols[i] = {c: v[m:][keep] for c, v in cols_held[i].items()}
            else:
                self._keys[i] = keys[i][:0]
                self._cols[i] = {c: v[:0] for c, v in cols_held[i].items()}
        return k0, out



class Envelope:
    """:func:`eha_analysis.plots.envelope` of a series arriving in pieces, in fixed memory.

    Up to ``4 * pairs`` samples: every sample (the figure is today's). Beyond: the minimum
    and maximum of each bucket of b consecutive samples (b doubles, merging neighbours,
    whenever there would be more than 2 * pairs buckets), and the first and last sample."""

    def __init__(self, pairs: int = 1000) -> None:
        self.pairs = pairs
        self._t: list[FloatArray] = []     # raw pieces while short
        self._y: list[FloatArray] = []
        self._raw = 0
        self.b: int | None = None          # samples per bucket once long
        # (tmin, ymin, tmax, ymax) arrays once long
        self._bk: tuple[FloatArray, ...] = ()
        self._carry: tuple[FloatArray, FloatArray] = (np.empty(0), np.empty(0))
        self.first: tuple[float, float] | None = None
        self.last: tuple[float, float] | None = None
        self.nonzero = False

    def add(self, t: FloatArray, y: FloatArray) -> None:
        t, y = np.asarray(t, float), np.asarray(y, float)
        if y.size == 0:
            return
        self.nonzero = self.nonzero or bool(np.any(y != 0))
        if self.first is None:
            self.first = (t[0], y[0])
        self.last = (t[-1], y[-1])
        if self.b is None:
            self._t.append(t)
            self._y.append(y)
            self._raw += y.size
            if self._raw <= 4 * self.pairs:
                return
            t, y = np.concatenate(self._t), np.concatenate(self._y)
            self._t, self._y = [], []
            self.b = 1
            self._bk = (np.empty(0),) * 4
        ct, cy = self._carry
        t, y = np.concatenate((ct, t)), np.concatenate((cy, y))
        full = (y.size // self.b) * self.b
        if full:
            tt, yy = t[:full].reshape(-1, self.b), y[:full].reshape(-1, self.b)
            rows = np.arange(tt.shape[0])
            lo, hi = np.argmin(yy, axis=1), np.argmax(yy, axis=1)
            new = (tt[rows, lo], yy[rows, lo], tt[rows, hi], yy[rows, hi])
            self._bk = tuple(np.concatenate((a, b)) for a, b in zip(self._bk, new,
                                                                      strict=True))
        self._carry = (t[full:], y[full:])
        while self._bk[0].size > 2 * self.pairs:
            self._merge()

    def _merge(self) -> None:
        m = (self._bk[0].size // 2) * 2
        tmin, ymin, tmax, ymax = (a[:m].reshape(-1, 2) for a in self._bk)
        rest = tuple(a[m:] for a in self._bk)
        lo = np.where(ymin[:, 1] < ymin[:, 0], 1, 0)
        hi = np.where(ymax[:, 1] > ymax[:, 0], 1, 0)
        r = np.arange(tmin.shape[0])
        merged = (tmin[r, lo], ymin[r, lo], tmax[r, hi], ymax[r, hi])
        assert self.b is not None
        self.b *= 2
        # an odd last bucket goes back to the carry's front: its samples are gone, so keep
        # it as its two extremes (at most two samples, still within one bucket)
        if rest[0].size:
            ct, cy = self._carry
            pts = sorted({(rest[0][0], rest[1][0]), (rest[2][0], rest[3][0])})
            self._carry = (np.concatenate(([p[0] for p in pts], ct)),
                           np.concatenate(([p[1] for p in pts], cy)))
        self._bk = merged

    def curve(self) -> tuple[FloatArray, FloatArray]:
        """(t, y) to draw."""
        if self.b is None:
            if not self._t:
                return np.empty(0), np.empty(0)
            return np.concatenate(self._t), np.concatenate(self._y)
        tmin, ymin, tmax, ymax = self._bk
        ct, cy = self._carry
        assert self.first is not None and self.last is not None     # set by the first add
        t = np.concatenate((tmin, tmax, ct, [self.first[0], self.last[0]]))
        y = np.concatenate((ymin, ymax, cy, [self.first[1], self.last[1]]))
        order = np.argsort(t, kind='stable')
        t, y = t[order], y[order]
        keep = np.ones(t.size, bool)
        keep[1:] = (t[1:] != t[:-1]) | (y[1:] != y[:-1])
        return t[keep], y[keep]


class SampleSteps:
    """The sample steps t[i+1] - t[i] of a series arriving in pieces, counted per value (a
    recorded run has few distinct ones): their median as ``np.median(np.diff(t))`` gives it,
    in memory independent of the run's length."""

    LIMIT = 100_000                # distinct steps at the most

    def __init__(self) -> None:
        self.counts: dict[float, int] = {}
        self.t_last: float | None = None

    def add(self, t: FloatArray) -> bool:
        """Count the steps of the (non-empty) piece ``t``; False once there are more than
        ``LIMIT`` distinct ones (the caller cannot stream the series)."""
        d = np.diff(t) if self.t_last is None else np.diff(np.concatenate(([self.t_last], t)))
        vals, cnt = np.unique(d, return_counts=True)
        for v, c in zip(vals.tolist(), cnt.tolist(), strict=True):
            self.counts[v] = self.counts.get(v, 0) + c
        self.t_last = float(t[-1])
        return len(self.counts) <= self.LIMIT

    def median(self) -> float | None:
        """The median step [s] (None before the second sample)."""
        total = sum(self.counts.values())
        if total == 0:
            return None
        want = [(total - 1) // 2, total // 2]
        got: list[float] = []
        acc = 0
        for v in sorted(self.counts):
            c = self.counts[v]
            while want and want[0] < acc + c:
                got.append(v)
                want.pop(0)
            acc += c
        return (got[0] + got[1]) / 2 if total % 2 == 0 else got[0]
