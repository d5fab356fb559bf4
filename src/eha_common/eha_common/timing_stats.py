"""Timing statistics of the plant's control period: latency, jitter, late and missed commands.

Pure Python + numpy (no ROS). Times are monotonic wall-clock seconds.

- latency: from publishing sample k to receiving the command stamped t_k;
- jitter (realtime): a tick's wall time minus the time it was scheduled for (the schedule
  restarts after an overrun of a whole period, so one overload does not count forever);
- a period is *on time* when the command for step k arrived before the tick that integrates
  step k (lockstep: always, by construction); a command that arrives after that tick is
  *late*; a step whose command had not arrived by its tick is *missed* (the valve then
  holds the previous command, or 0 once the watchdog trips).

Memory is fixed whatever the run's length: latency and jitter go to :class:`Quantiles`
(exact below ``Quantiles.EXACT`` samples, then a log-spaced histogram), the publication
times and answered steps are windows of the last 1000 steps.
"""

import math

import numpy as np
import numpy.typing as npt


class Quantiles:
    """Streaming percentiles of non-negative values (seconds) in fixed memory.

    Up to ``EXACT`` samples are kept and ``percentile`` is numpy's (linear interpolation);
    beyond that they are folded into a histogram of ``PER_DECADE`` log-spaced bins per
    decade from ``LOW`` to ``HIGH`` (values outside go to the end bins), and a percentile is
    interpolated linearly inside its bin: relative error <= 10 ** (1 / PER_DECADE) - 1
    (0.6 %). Count, maximum and minimum stay exact.
    """

    EXACT = 4096
    PER_DECADE = 400
    LOW, HIGH = 1e-9, 1e3          # s: 1 ns to 1000 s

    def __init__(self) -> None:
        self._values: list[float] | None = []
        self._hist: npt.NDArray[np.int64] | None = None
        self.count = 0
        self.max = -math.inf
        self.min = math.inf
        decades = math.log10(self.HIGH / self.LOW)
        self._bins = int(round(decades * self.PER_DECADE))
        self._edges: npt.NDArray[np.float64] | None = None

    def __len__(self) -> int:
        return self.count

    def add(self, value: float) -> None:
        value = float(value)
        self.count += 1
        if value > self.max:
            self.max = value
        if value < self.min:
            self.min = value
        if self._hist is None:
            assert self._values is not None
            self._values.append(value)
            if len(self._values) > self.EXACT:
                self._fold()
        else:
            self._hist[self._bin(value)] += 1

    def _bin(self, value: float) -> int:
        if not value > self.LOW:
            return 0
        i = int(math.log10(value / self.LOW) * self.PER_DECADE)
        return i if i < self._bins else self._bins - 1

    def _fold(self) -> None:
        assert self._values is not None
        self._hist = np.zeros(self._bins, dtype=np.int64)
        self._edges = self.LOW * 10.0 ** (np.arange(self._bins + 1) / self.PER_DECADE)
        for v in self._values:
            self._hist[self._bin(v)] += 1
        self._values = None

    def percentile(self, q: float) -> float:
        """The q-th percentile (0-100); nan without samples."""
        if self.count == 0:
            return float('nan')
        if self._hist is None:
            return float(np.percentile(np.asarray(self._values), q))
        assert self._edges is not None
        rank = q / 100.0 * (self.count - 1)           # numpy's linear definition
        cum = np.cumsum(self._hist)
        i = int(np.searchsorted(cum, rank + 1, side='left'))
        i = min(i, self._bins - 1)
        before = cum[i - 1] if i else 0
        frac = (rank + 1 - before) / self._hist[i] if self._hist[i] else 0.0
        lo, hi = self._edges[i], self._edges[i + 1]
        value = lo + (hi - lo) * min(max(frac, 0.0), 1.0)
        return float(min(max(value, self.min), self.max))


class TimingStats:
    def __init__(self, ts: float) -> None:
        self.ts = float(ts)
        self.t_start: float | None = None
        self._pub_time: dict[int, float] = {}
        self._latency = Quantiles()
        self._jitter = Quantiles()
        self._answered: set[int] = set()
        self.steps = 0
        self.on_time = 0
        self.late = 0
        self.missed = 0

    def start(self, now: float) -> None:
        self.t_start = now

    def published(self, k: int, now: float) -> None:
        self._pub_time[k] = now
        # keep a bounded window of publication times
        old = k - 1000
        self._pub_time.pop(old, None)
        self._answered.discard(old)  # lockstep never ticks: keep the set bounded too

    def command(self, k_cmd: int, k_now: int, now: float) -> None:
        """Command for step k_cmd received while the plant is at step k_now (counted once
        per step: a duplicate is neither a latency sample nor a step)."""
        if k_cmd == k_now:
            if k_cmd in self._answered:
                return
            t_pub = self._pub_time.get(k_cmd)
            if t_pub is not None:
                self._latency.add(now - t_pub)
            self._answered.add(k_cmd)
        elif k_cmd < k_now:
            t_pub = self._pub_time.get(k_cmd)
            if t_pub is not None:
                self._latency.add(now - t_pub)
            self.late += 1

    def tick(self, k_next: int, now: float, scheduled: float) -> None:
        """Realtime tick, due at ``scheduled``, that integrates step k_next - 1."""
        k = k_next - 1
        self.steps += 1
        if k in self._answered:
            self.on_time += 1
            self._answered.discard(k)
        else:
            self.missed += 1
        self._jitter.add(abs(now - scheduled))

    def summary(self, now: float) -> dict[str, float]:
        wall = (now - self.t_start) if self.t_start is not None else 0.0
        steps = self.steps if self._jitter else len(self._latency)
        sim = steps * self.ts
        out: dict[str, float] = {
            'steps': steps,
            'sim_time': sim,
            'wall_time': wall,
            'speed_factor': sim / wall if wall > 0 else 0.0,
        }
        if self._latency:
            lat = self._latency
            out['latency_p50_us'] = lat.percentile(50) * 1e6
            out['latency_p99_us'] = lat.percentile(99) * 1e6
            out['latency_max_us'] = lat.max * 1e6
        if self._jitter:
            jit = self._jitter
            out['period_jitter_p50_us'] = jit.percentile(50) * 1e6
            out['period_jitter_p99_us'] = jit.percentile(99) * 1e6
            out['period_jitter_max_us'] = jit.max * 1e6
            out['on_time_fraction'] = self.on_time / self.steps if self.steps else 0.0
            out['late_commands'] = self.late
            out['missed_commands'] = self.missed
        else:
            out['on_time_fraction'] = 1.0 if self._latency else 0.0
            out['late_commands'] = 0
            out['missed_commands'] = 0
        return out
