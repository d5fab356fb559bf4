"""Matching samples across nodes: the data-flow rule of docs/architecture.md section 2.

A block computes its step-k output from the plant's sample k and the other blocks' outputs
of step k-1. :class:`StepSync` buffers what arrives (in any order) and hands out the steps
that are complete.

- lockstep: steps are released strictly in order, each only once the state of step k and
  every other input of step k-1 are present, so a run is deterministic whatever the
  arrival order.
- realtime: the newest state is released at once with the latest value of each other input
  (zeros before the first), and how stale each input was is counted.

Pure Python, no ROS: the node shells feed it and publish what it releases.
"""

from dataclasses import dataclass, field


@dataclass
class SyncStats:
    """Counters for diagnostics."""

    released: int = 0
    skipped_states: int = 0        # realtime: states replaced by a newer one before use
    stale_inputs: int = 0          # realtime: inputs older than step k-1 when used
    late_inputs: int = 0           # inputs for a step already released (ignored)
    stale_by_input: dict = field(default_factory=dict)


class StepSync:
    """Buffer for the state of step k and the other inputs of step k-1.

    Parameters
    ----------
    inputs : dict
        input name -> number of values (the step -1 value is that many zeros).
    lockstep : bool
        Release steps in order when complete (True) or newest-first at once (False).
    """

    def __init__(self, inputs, lockstep=True):
        self.lockstep = bool(lockstep)
        self._zeros = {name: (0.0,) * int(n) for name, n in inputs.items()}
        self._states = {}
        self._inputs = {name: {} for name in inputs}
        self._latest = {name: (-1, zeros) for name, zeros in self._zeros.items()}
        self.next_step = 0
        self.stats = SyncStats(stale_by_input={name: 0 for name in inputs})

    def add_state(self, k, state):
        if k < self.next_step:
            self.stats.late_inputs += 1
            return
        self._states[k] = state

    def add_input(self, name, k, values):
        if name not in self._inputs:
            raise KeyError(f'unknown input {name!r}')
        if k >= self._latest[name][0]:
            self._latest[name] = (k, tuple(values))
        if self.lockstep:
            if k < self.next_step - 1:
                self.stats.late_inputs += 1
                return
            self._inputs[name][k] = tuple(values)

    def pop_ready(self):
        """Steps now complete: a list of (k, state, {input: values of step k-1})."""
        return self._pop_lockstep() if self.lockstep else self._pop_realtime()

    def _pop_lockstep(self):
        out = []
        while True:
            k = self.next_step
            if k not in self._states:
                break
            prev = {}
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

    def _pop_realtime(self):
        if not self._states:
            return []
        k = max(self._states)
        state = self._states[k]
        self.stats.skipped_states += len(self._states) - 1
        self._states.clear()
        prev = {}
        for name, (kin, values) in self._latest.items():
            prev[name] = values
            if k > 0 and kin < k - 1:
                self.stats.stale_inputs += 1
                self.stats.stale_by_input[name] += 1
        self.next_step = k + 1
        self.stats.released += 1
        return [(k, state, prev)]
