"""Starting the whole system in one of two layouts of the same nodes (eha_common.blocks):

- ``composed``: one process (``eha_system``) holds every block and the recorder as separate
  rclpy nodes (the default: deliveries inside one process cost about 15 times less);
- ``processes``: one process per block, each its own executable (``ros2 run``), the
  recorder in another;
- ``two-hosts`` (``eha run`` only, root): the processes of ``processes`` on two emulated
  hosts, two network namespaces joined by a veth pair (:mod:`eha_bringup.netns`): the
  plant and the force loop on host A, the other blocks and the recorder on host B
  (:func:`eha_bringup.layouts.host_a`), each started as ``ip netns exec NS <its command>``
  with DDS discovery over the link (``ROS_AUTOMATIC_DISCOVERY_RANGE=SUBNET``, the other
  host's address in ``ROS_STATIC_PEERS``) and UDPv4 as the only transport (no shared
  memory); the recorder subscribes (no spools: docs/scale.md section 4); both namespaces
  are removed when the run ends, whatever happened (:meth:`System.stop`), and those of a
  bringup killed before it could are removed by the next two-hosts run.

The rooms: :mod:`eha_bringup.supervisor` (:class:`System`: the processes of one run, started
and stopped in order), :mod:`eha_bringup.child` (one process: its log, its status pipe, its
stop), :mod:`eha_bringup.domain` (the run's ROS_DOMAIN_ID and /dev/shm),
:mod:`eha_bringup.bagdir` (the bag directory's claim and the finalised bag's check),
:mod:`eha_bringup.console` (the progress line and the echo of warnings),
:mod:`eha_bringup.layouts` (which processes, on which host).

:func:`run_scenario` is what ``eha run`` and ``eha compare`` call. It

- picks its own ROS_DOMAIN_ID (a free one, held with a lock file so two runs on one machine
  never share it; overridable) and keeps discovery on localhost;
- records the processes layout through spools (eha_common.spool: each node appends what it
  publishes to a file of its own in the run's log directory, the recorder merges them;
  lossless by construction in both modes); ``System(spool=False)`` subscribes instead;
- starts the recorder first (when recording), then the nodes, each with the common and the
  scenario's parameter files from ``eha_bringup/config`` plus an overrides file; every
  process publishes synchronously with the project's Fast DDS profile
  (:func:`eha_bringup.system.dds_environment`); in lockstep with a recorder the plant waits
  for the recorder's acknowledgements (lossless by construction);
- schedules every process as :mod:`eha_bringup.scheduling` derives from the block table: in
  real time the critical path (plant, force loop) at SCHED_FIFO priority 60, the other
  blocks below it, where the OS permits it, as ros2_control does for its control loop; in
  lockstep with the processes layout SCHED_BATCH, each process pinned to one half of the
  CPUs (about twice the speed on two cores); ``sched='normal'`` leaves the OS defaults;
- claims the bag directory first, atomically (``os.mkdir``): of two runs with the same bag
  name the loser stops at once, before it starts anything, and never touches the winner's
  files; a bag name that would leave the bags directory, or a bags directory that cannot be
  one, is refused the same way (:func:`bag_name_problem`, :func:`bags_dir_problem`);
- shows progress (sim time / duration, speed factor) from the plant's structured status
  (eha_common.status: one JSON line per event on a pipe of each process's own; no log is
  scraped), and echoes every process's WARN and ERROR lines to the console, at most one
  per node per second (:class:`LogEcho`; the composed layout's one log is throttled per
  ``[node]`` tag);
- stops the run at once when the recorder reports in its status that it failed (disk full:
  one line naming the cause) and, in lockstep, when any other node exits; in real time a
  node other than the plant that exits is reported at once and the run goes on to its end
  (the plant's watchdog makes the valve safe), then fails;
- when the plant finishes (or fails, or any process exits with an error, or on Ctrl-C)
  stops the nodes with SIGINT, the recorder last so that it drains and finalises the bag,
  checks every exit code and, from the finalised bag, that it holds every sample.
"""

import signal
import sys
import tempfile
import threading
import time
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from types import FrameType
from typing import Any, TextIO

from eha_bringup.bagdir import (
    bag_name_problem,
    bags_dir_problem,
    claim_bag_dir,
    default_bag_name,
    release_bag_dir,
)
from eha_bringup.child import PROCESS_SPECS, SYSTEM, ExitCode
from eha_bringup.console import LogEcho, ProgressLine
from eha_bringup.domain import dds_shm_files, remove_stale_shm
from eha_bringup.supervisor import System
from eha_common import status as node_status

#: what other modules and tests import from here (kept where the rooms moved them from)
__all__ = ['PROCESS_SPECS', 'SYSTEM', 'LogEcho', 'RunOutcome', 'System', 'bag_name_problem',
           'bags_dir_problem', 'claim_bag_dir', 'dds_shm_files', 'release_bag_dir',
           'remove_stale_shm', 'run_scenario']


@dataclass
class RunOutcome:
    returncode: int
    bag_path: Path | None
    wall_time: float
    sim_time: float
    exit_codes: dict[str, ExitCode]
    log_dir: Path
    message: str = ''
    #: two-hosts: the byte and packet counts of host A's end of the link (netns.stats)
    link_stats: dict[str, int] = field(default_factory=dict)


class RunWatch:
    """What the processes of a run report while it runs: the plant's progress (its status
    events, to the progress line), the recorder's failure (the first one it reports), every
    line (to the echo of warnings and errors)."""

    def __init__(self, progress: ProgressLine, echo: LogEcho) -> None:
        self.progress, self.echo = progress, echo
        self.recorder_error: str | None = None

    def on_status(self, status: node_status.Status) -> None:
        values = status.values
        if status.event in (node_status.PROGRESS, node_status.COMPLETE) \
                and status.node == 'plant':
            self.progress.update(float(values.get('t') or 0.0),
                                 float(values.get('speed') or 0.0))
        elif status.event == node_status.RECORDING_STOPPED and self.recorder_error is None:
            self.recorder_error = str(values.get('error', '')).strip()

    def on_line(self, process: str, line: str) -> None:
        self.echo(process, line)


def run_scenario(controller: str, trajectory: str, case: str, *, mode: str = 'lockstep',
                 layout: str = 'composed', duration: float | None = None, record: bool = True,
                 bag_name: str | None = None, bags_dir: str | Path = 'bags',
                 overrides: Mapping[str, Any] | None = None, progress: bool = True,
                 domain_id: int | None = None, out: TextIO = sys.stderr, sched: str = 'auto',
                 echo_period: float = 1.0) -> RunOutcome:
    """Run one scenario through the ROS 2 nodes; see the module docstring.

    Raises, with nothing started and nothing left behind: FileExistsError if the bag exists
    (another run claimed it), RuntimeError (one line) for a bag name or bags directory that
    cannot be used, FileNotFoundError for a missing parameter file."""
    t_start = time.monotonic()
    name = bag_name or default_bag_name(controller, trajectory, case, mode)
    bag_path: Path | None = None
    created: list[Path] = []
    if record:
        problem = bag_name_problem(name) or bags_dir_problem(bags_dir)
        if problem:
            raise RuntimeError(problem)
        bag_path = (Path(bags_dir) / name).resolve()
        created = claim_bag_dir(bag_path)     # atomic: the loser of a race stops here
    line = ProgressLine(out, name, show=progress)
    watch = RunWatch(line, LogEcho(out, echo_period, before_write=line.clear))
    try:
        sysm = System(controller, trajectory, case, mode=mode, layout=layout,
                      duration=duration, bag_path=bag_path, overrides=overrides,
                      domain_id=domain_id, log_dir=tempfile.mkdtemp(prefix=f'eha-{name}-'),
                      on_status=watch.on_status, on_line=watch.on_line, sched=sched)
    except BaseException:
        if bag_path is not None:
            release_bag_dir(bag_path, created)
        raise
    line.duration = sysm.duration
    interrupted = threading.Event()
    previous = signal.getsignal(signal.SIGINT)

    def on_signal(signum: int, frame: FrameType | None) -> None:
        interrupted.set()

    main_thread = threading.current_thread() is threading.main_thread()
    if main_thread:
        signal.signal(signal.SIGINT, on_signal)
        signal.signal(signal.SIGTERM, on_signal)
    died: dict[str, int] = {}   # real time: nodes that exited during the run (it goes on)
    try:
        plant_code: int | None = None
        try:
            sysm.start()
            plant_code, message = _supervise(sysm, mode, interrupted, died, line, out)
        finally:
            codes = sysm.stop(plant_code)
            watch.echo.flush()
            line.end()
            if main_thread:
                signal.signal(signal.SIGINT, previous)
                signal.signal(signal.SIGTERM, signal.SIG_DFL)
    except BaseException:
        if bag_path is not None:
            release_bag_dir(bag_path, created)
        raise
    if not message and died:
        message = '; '.join(f'{n} exited with {c} during the run' for n, c in died.items()) \
            + ':\n' + _tail(sysm, next(iter(died)))
    recorder_error = watch.recorder_error
    if recorder_error:
        message = f'recording failed: {recorder_error}'
    params_error = ''
    if bag_path is not None and release_bag_dir(bag_path, created):
        bag_path = None     # nothing was recorded (the system failed before the recorder)
    else:
        params_error = sysm.write_params()
    if sysm.warning and not recorder_error:
        out.write(f'warning: {sysm.warning}\n')
    if sysm.note:
        out.write(f'note: {sysm.note}\n')
    ok = all(c == 0 for c in codes.values()) and not message and not params_error
    if not ok and not message:
        bad = {k: v for k, v in codes.items() if v != 0}
        message = params_error or f'processes exited with {bad}'
        if codes.get('plant') not in (0, None):
            message += '\nplant log:\n' + sysm.procs['plant'].tail()
    if sysm.warning and ok:
        ok, message = False, sysm.warning
    stopped = interrupted.is_set()
    rc = 0 if ok and not stopped else (130 if stopped else 1)
    return RunOutcome(returncode=rc, bag_path=bag_path, wall_time=time.monotonic() - t_start,
                      sim_time=line.sim, exit_codes=codes, log_dir=sysm.log_dir,
                      message=message, link_stats=sysm.link_stats)


def _tail(sysm: System, pname: str) -> str:
    """The last lines of the log of process ``pname`` (a node or 'recorder')."""
    proc = sysm.recorder if pname == 'recorder' else sysm.procs[pname]
    return proc.tail() if proc is not None else ''


def _supervise(sysm: System, mode: str, interrupted: threading.Event, died: dict[str, int],
               line: ProgressLine, out: TextIO) -> tuple[int | None, str]:
    """Wait for the plant's end -> (its exit code or None, the run's error message or '').

    A failed recorder stops the run at once (the recording is the run's product), so does
    any failed node in lockstep (it cannot go on without every node); in real time a node
    that exits is reported once, added to ``died`` and the run goes on to its end (the
    plant's watchdog makes the valve safe). Ctrl-C (``interrupted``): 'interrupted'."""
    plant = sysm.procs['plant']
    plant_code, message = None, ''
    while not interrupted.is_set():
        plant_code = plant.wait(0.1)
        if plant_code is not None:
            break
        failed = {n: c for n, c in sysm.exited().items() if c != 0 and n not in died}
        if not failed:
            continue
        pname, code = next(iter(failed.items()))
        if pname == 'recorder' or mode != 'realtime':
            message = f'{pname} exited with {code} during the run:\n' + _tail(sysm, pname)
            break
        for pname, code in failed.items():
            died[pname] = code
            line.clear()
            out.write(f'eha: {pname} exited with {code} during the run; the run goes '
                      'on to its end (the plant\'s watchdog makes the valve safe)\n')
            out.flush()
    if interrupted.is_set() and plant_code is None:
        message = 'interrupted'
    return plant_code, message
