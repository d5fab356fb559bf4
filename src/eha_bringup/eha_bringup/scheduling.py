"""How the operating system runs each process of a run: policy, priority and CPUs.

What the bringup applies to every process it starts (before ``exec``, so that every thread
the process creates, Fast DDS's included, inherits it), derived from the block table
(``priority`` and ``cpu_group`` of each ``eha_common.blocks.Block``):

- **real time**, both layouts: SCHED_FIFO at the block's priority where the OS permits it
  (root or CAP_SYS_NICE; otherwise normal scheduling), as ros2_control does for its control
  loop; no pinning (measured: pinning did not raise the on-time fraction);
- **lockstep, processes layout**: SCHED_BATCH (no wake-up preemption: a process woken by a
  delivery waits until the running one blocks, instead of interrupting it) and each process
  pinned to the CPUs of its ``cpu_group`` (group 0, the plant and the two loops, on the first
  half of the allowed CPUs; group 1, the observers, the monitor and the recorder, on the
  other). On this 2-core VM a delivery between two processes on one CPU costs about half the
  CPU of one that wakes the other CPU; ``python bench/bench_nodes.py --only
  layout=processes,mode=lockstep [--sched normal]`` measures both (docs/performance.md);
- **lockstep, two-hosts layout** (eha_bringup.netns): as ``processes``; its two hosts share
  this machine's CPUs, and the recorder subscribes (no spools), so it is pinned to group 1;
- **lockstep, composed layout**: normal scheduling (one process; measured: SCHED_BATCH
  changes nothing there).

- **the recorder that merges spools** (processes layout, recording; eha_common.spool), both
  modes: SCHED_BATCH, nice +19, unpinned (``SPOOL_RECORDER``): it has no deadline, may lag
  and catches up at the end.

``normal`` scheduling (``eha run --sched normal``) leaves every process as the OS starts it.
Nothing here needs privileges except SCHED_FIFO; where a setting is refused the process runs
with the default instead.
"""

import dataclasses
import os
from collections.abc import Iterable

from eha_common.blocks import Block

#: the values of ``eha run --sched`` (and eha compare, bench_nodes)
CHOICES = ('auto', 'normal')


@dataclasses.dataclass(frozen=True)
class Sched:
    """One process: SCHED_FIFO at ``priority`` (> 0), else SCHED_BATCH if ``batch``, else
    normal; pinned to ``cpus`` (None: wherever the OS puts it)."""

    priority: int = 0
    batch: bool = False
    cpus: tuple[int, ...] | None = None
    #: added to the process's nice value (the spooling recorder: 19)
    nice: int = 0

    def apply(self) -> None:
        """Apply to the calling process (a ``preexec_fn``); a refused setting is skipped."""
        if self.nice:
            try:
                os.nice(self.nice)
            except OSError:
                pass
        if self.cpus:
            try:
                os.sched_setaffinity(0, self.cpus)
            except OSError:
                pass
        try:
            if self.priority > 0:
                os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(self.priority))
            elif self.batch:
                os.sched_setscheduler(0, os.SCHED_BATCH, os.sched_param(0))
        except OSError:
            pass

    def describe(self) -> str:
        policy = (f'SCHED_FIFO {self.priority}' if self.priority > 0
                  else 'SCHED_BATCH' if self.batch else 'normal')
        if self.nice:
            policy += f' nice +{self.nice}'
        where = f' on CPU {",".join(map(str, self.cpus))}' if self.cpus else ''
        return policy + where


def cpu_groups(cpus: Iterable[int]) -> tuple[tuple[int, ...], tuple[int, ...]] | None:
    """The allowed CPUs split in two halves (group 0, group 1); None with fewer than two."""
    ordered = sorted(cpus)
    if len(ordered) < 2:
        return None
    half = len(ordered) // 2
    return tuple(ordered[:half]), tuple(ordered[half:])


#: the recorder that merges the nodes' spools (eha_common.spool) needs no deadline: it may
#: lag and catches up at the end, so it runs on what the chain leaves (SCHED_BATCH, nice
#: +19, unpinned), in both modes
SPOOL_RECORDER = Sched(batch=True, nice=19)


def plan(mode: str, layout: str, specs: Iterable[Block], sched: str = 'auto',
         cpus: Iterable[int] | None = None, spool: bool = False) -> dict[str, Sched]:
    """{process name: Sched} for a run; ``specs``: the :class:`eha_common.blocks.Block` of
    each process it may start (the blocks, the recorder, the composed layout's process).
    ``cpus``: the CPUs the run may use (default: this process's affinity). ``spool``: the
    recorder merges the nodes' spool files (processes layout, recording): SPOOL_RECORDER."""
    if sched not in CHOICES:
        raise ValueError(f'unknown scheduling {sched!r} (choose from {", ".join(CHOICES)})')
    if sched == 'normal':
        return {}
    out = _plan(mode, layout, specs, cpus)
    if spool:
        out['recorder'] = SPOOL_RECORDER
    return out


def _plan(mode: str, layout: str, specs: Iterable[Block],
          cpus: Iterable[int] | None) -> dict[str, Sched]:
    if mode == 'realtime':
        return {b.name: Sched(priority=b.priority) for b in specs}
    if layout not in ('processes', 'two-hosts'):     # two-hosts: the same processes
        return {}
    groups = cpu_groups(os.sched_getaffinity(0) if cpus is None else cpus)
    return {b.name: Sched(batch=True, cpus=groups[b.cpu_group] if groups else None)
            for b in specs}
