"""Matching samples across nodes: the data-flow rule of docs/architecture.md section 2.

A block computes its step-k output from the plant's sample k and the other blocks' outputs
of step k-1. :class:`StepSync` buffers what arrives (in any order) and hands out the steps
that are complete.

- lockstep: steps are released strictly in order, each only once the state of step k and
  every other input of step k-1 are present, so a run is deterministic whatever the
  arrival order.
- realtime: the newest state is released at once with the latest value of each other input
  (zeros before the first), and how stale each input was is counted (``ages``).
- realtime, ``every_state`` (a block no other block reads, the fault monitor): every state is
  released, in order, each with the input of step k-1 if it is still held (the latest older
  one else): such a block may fall behind and catch up, but it skips no step, so its output
  has a sample for every step of the run.

Stamps outside a window around the current step are refused and counted, in both modes, so
no single message can freeze or steer the chain: lockstep accepts states and inputs at most
``window`` steps ahead of the newest stamp accepted so far on any of the node's topics (each
legitimate stream advances one step at a time, but the streams drain at different rates and a
block off the critical path, such as the fault monitor, may lag the plant by hundreds of
steps: the window follows the streams, not the block's own step);
realtime accepts a state newer than the last one released and at most ``window`` steps
ahead of where the wall clock says the plant can be (it cannot outrun real time; the node
gives a window of twice its reader's depth, what a backlog can skip), and inputs at most
``window`` steps ahead of the newest stamp.

Pure Python, no ROS: the node shells feed it and publish what it releases.
"""

from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field

#: the values of one sample (the state (z, v, F) or an input's FIELDS)
Vec = tuple[float, ...]
#: a step released: (k, state of step k, {input name: values of step k-1})
Ready = tuple[int, Vec, dict[str, Vec]]


@dataclass
class SyncStats:
    """Counters for diagnostics."""

    released: int = 0
    skipped_states: int = 0        # realtime: states replaced by a newer one before use
    stale_inputs: int = 0          # realtime: inputs older than step k-1 when used
    late_inputs: int = 0           # inputs for a step already released (ignored)
    rejected_stamps: int = 0       # stamps outside the window (refused)
    stale_by_input: dict[str, int] = field(default_factory=dict)


class StepSync:
    """Buffer for the state of step k and the other inputs of step k-1.

    Parameters
    ----------
    inputs : dict
        input name -> number of values (the step -1 value is that many zeros).
    lockstep : bool
        Release steps in order when complete (True) or newest-first at once (False).
    """

    def __init__(self, inputs: Mapping[str, int], lockstep: bool = True, window: int = 50,
                 ts: float = 1e-3, every_state: bool = False) -> None:
        self.lockstep = bool(lockstep)
        self.every_state = bool(every_state) and not self.lockstep
        #: every_state: the recent values of each input by step (the last ``window``)
        self._recent: dict[str, dict[int, Vec]] = {name: {} for name in inputs}
        self.window = int(window)
        self.ts = float(ts)
        self._lead: float | None = None  # realtime: max of k - now / ts over accepted states
        self._newest = -1
        self._newest_any = -1           # newest stamp accepted on any topic
        self.ages = {name: 0 for name in inputs}
        self._zeros = {name: (0.0,) * int(n) for name, n in inputs.items()}
        self._states: dict[int, Vec] = {}
        self._inputs: dict[str, dict[int, Vec]] = {name: {} for name in inputs}
        self._latest: dict[str, tuple[int, Vec]] = {name: (-1, zeros)
                                                     for name, zeros in self._zeros.items()}
        self.next_step = 0
        self.stats = SyncStats(stale_by_input={name: 0 for name in inputs})

    def _state_in_window(self, k: int, now: float) -> bool:
        if self.lockstep:
            return k <= max(self._newest_any, self.next_step - 1) + 1 + self.window
        # the bound follows the most advanced state accepted so far (k - now / ts at its
        # arrival): the plant cannot run ahead of its wall-clock schedule, so no legitimate
        # state exceeds it; a state taken late from a backlog (after a stall) does not pull
        # the bound back (anchored on the last state released, a node that stalled for 250
        # ms refused every later state: it stopped for good, measured)
        if self._lead is None:
            return k >= 0
        return k <= self._lead + now / self.ts + self.window

    def add_state(self, k: int, state: Vec, now: float = 0.0) -> bool:
        """Buffer the state of step k (``now``: monotonic wall time, realtime); False if
        it was refused (late or outside the window)."""
        if k < self.next_step:
            self.stats.late_inputs += 1
            return False
        if not self._state_in_window(k, now):
            self.stats.rejected_stamps += 1
            return False
        self._states[k] = state
        self._newest = max(self._newest, k)
        self._newest_any = max(self._newest_any, k)
        if not self.lockstep:
            self._now = now
            lead = k - now / self.ts
            if self._lead is None or lead > self._lead:
                self._lead = lead
        return True

    def add_input(self, name: str, k: int, values: Iterable[float]) -> bool:
        """Buffer input ``name`` of step k; False if it was refused."""
        if name not in self._inputs:
            raise KeyError(f'unknown input {name!r}')
        ahead = max(self._newest_any, self.next_step - 1) + 1
        if k > ahead + self.window:
            self.stats.rejected_stamps += 1
            return False
        self._newest_any = max(self._newest_any, k)
        if k >= self._latest[name][0]:
            self._latest[name] = (k, tuple(values))
        if self.every_state:
            recent = self._recent[name]
            recent[k] = tuple(values)
            recent.pop(k - self.window, None)
            if len(recent) > 2 * self.window:       # stamps that jumped: keep it bounded
                for j in [j for j in recent if j < k - self.window]:
                    del recent[j]
        if self.lockstep:
            if k < self.next_step - 1:
                self.stats.late_inputs += 1
                return False
            self._inputs[name][k] = tuple(values)
        return True

    def pop_ready(self) -> list[Ready]:
        """Steps now complete: a list of (k, state, {input: values of step k-1})."""
        return self._pop_lockstep() if self.lockstep else self._pop_realtime()

    def _pop_lockstep(self) -> list[Ready]:
        out: list[Ready] = []
        while True:
            k = self.next_step
            if k not in self._states:
                break
            prev: dict[str, Vec] = {}
            for name, buf in self._inputs.items():
                if k == 0:
                    prev[name] = self._zeros[name]
                elif k - 1 in buf:
                    prev[name] = buf[k - 1]
                else:
                    return out
            out.append((k, self._states.pop(k), prev))
            for buf in self._inputs.values():
                buf.pop(k - 1, None)
            self.next_step = k + 1
            self.stats.released += 1
        return out

    def _pop_every(self) -> list[Ready]:
        out: list[Ready] = []
        for k in sorted(self._states):
            state = self._states.pop(k)
            prev: dict[str, Vec] = {}
            for name, recent in self._recent.items():
                values = recent.get(k - 1) if k > 0 else self._zeros[name]
                kin = k - 1
                if values is None:          # not (or no longer) held: the latest older one
                    older = [j for j in recent if j < k - 1]
                    kin = max(older) if older else -1
                    values = recent[kin] if older else self._zeros[name]
                    if k > 0:
                        self.stats.stale_inputs += 1
                        self.stats.stale_by_input[name] += 1
                prev[name] = values
                self.ages[name] = (k - 1) - kin if k > 0 else 0
            self.next_step = k + 1
            self.stats.released += 1
            out.append((k, state, prev))
        return out

    def _pop_realtime(self) -> list[Ready]:
        if not self._states:
            return []
        if self.every_state:
            return self._pop_every()
        k = max(self._states)
        state = self._states[k]
        self.stats.skipped_states += len(self._states) - 1
        self._states.clear()
        prev: dict[str, Vec] = {}
        for name, (kin, values) in self._latest.items():
            prev[name] = values
            self.ages[name] = (k - 1) - kin if k > 0 else 0
            if k > 0 and kin < k - 1:
                self.stats.stale_inputs += 1
                self.stats.stale_by_input[name] += 1
        self.next_step = k + 1
        self.stats.released += 1
        return [(k, state, prev)]
