"""Timing statistics of the plant's control period: latency, jitter, late and missed commands.

Pure Python + numpy (no ROS). Times are monotonic wall-clock seconds.

- latency: from publishing sample k to receiving the command stamped t_k;
- jitter (realtime): a tick's wall time minus the time it was scheduled for (the schedule
  restarts after an overrun of a whole period, so one overload does not count forever);
- a period is *on time* when the command for step k arrived before the tick that integrates
  step k (lockstep: always, by construction); a command that arrives after that tick is
  *late*; a step whose command had not arrived by its tick is *missed* (the valve then
  holds the previous command, or 0 once the watchdog trips).
"""

import numpy as np


class TimingStats:
    def __init__(self, ts):
        self.ts = float(ts)
        self.t_start = None
        self._pub_time = {}
        self._latency = []
        self._jitter = []
        self._answered = set()
        self.steps = 0
        self.on_time = 0
        self.late = 0
        self.missed = 0

    def start(self, now):
        self.t_start = now

    def published(self, k, now):
        self._pub_time[k] = now
        # keep a bounded window of publication times
        old = k - 1000
        self._pub_time.pop(old, None)
        self._answered.discard(old)  # lockstep never ticks: keep the set bounded too

    def command(self, k_cmd, k_now, now):
        """Command for step k_cmd received while the plant is at step k_now (counted once
        per step: a duplicate is neither a latency sample nor a step)."""
        if k_cmd == k_now:
            if k_cmd in self._answered:
                return
            t_pub = self._pub_time.get(k_cmd)
            if t_pub is not None:
                self._latency.append(now - t_pub)
            self._answered.add(k_cmd)
        elif k_cmd < k_now:
            t_pub = self._pub_time.get(k_cmd)
            if t_pub is not None:
                self._latency.append(now - t_pub)
            self.late += 1

    def tick(self, k_next, now, scheduled):
        """Realtime tick, due at ``scheduled``, that integrates step k_next - 1."""
        k = k_next - 1
        self.steps += 1
        if k in self._answered:
            self.on_time += 1
            self._answered.discard(k)
        else:
            self.missed += 1
        self._jitter.append(now - scheduled)

    def summary(self, now):
        wall = (now - self.t_start) if self.t_start is not None else 0.0
        steps = self.steps if self._jitter else len(self._latency)
        sim = steps * self.ts
        out = {
            'steps': steps,
            'sim_time': sim,
            'wall_time': wall,
            'speed_factor': sim / wall if wall > 0 else 0.0,
        }
        if self._latency:
            lat = np.asarray(self._latency) * 1e6
            out['latency_p50_us'] = float(np.percentile(lat, 50))
            out['latency_p99_us'] = float(np.percentile(lat, 99))
            out['latency_max_us'] = float(lat.max())
        if self._jitter:
            jit = np.abs(np.asarray(self._jitter)) * 1e6
            out['period_jitter_p50_us'] = float(np.percentile(jit, 50))
            out['period_jitter_p99_us'] = float(np.percentile(jit, 99))
            out['period_jitter_max_us'] = float(jit.max())
            out['on_time_fraction'] = self.on_time / self.steps if self.steps else 0.0
            out['late_commands'] = self.late
            out['missed_commands'] = self.missed
        else:
            out['on_time_fraction'] = 1.0 if self._latency else 0.0
            out['late_commands'] = 0
            out['missed_commands'] = 0
        return out
