"""One child process of a run: its command line, its log, its status pipe, its stop.

Every process a run starts is a :class:`ChildProcess`: its output (stdout and stderr) goes
line by line to its log file and to an ``on_line`` callback (the console's echo of warnings),
and its structured status (eha_common.status: progress, a recording that stopped) comes
through a pipe of its own, one JSON line per event, to an ``on_status`` callback: nothing
is read back out of a log. :func:`stop_processes` stops processes in the order given, with
SIGINT, then SIGTERM, then SIGKILL.
"""

import contextlib
import os
import signal
import subprocess
import threading
from collections.abc import Callable, Iterable, Mapping, Sequence
from pathlib import Path

from ament_index_python.packages import get_package_prefix

from eha_bringup.scheduling import Sched
from eha_common import blocks
from eha_common import status as node_status

#: the composed layout's process
SYSTEM = blocks.Block('system', 'eha_bringup', 'eha_system', '', (), (), '', sim_time=False,
                      priority=60)
#: every process a run may start (the blocks, the recorder, the composed layout's process)
PROCESS_SPECS = (*blocks.BLOCKS, blocks.RECORDER, SYSTEM)

#: called with each line a process writes (newline included)
OnLine = Callable[[str], None]
#: called with each status event a process reports
OnStatus = Callable[[node_status.Status], None]
#: an exit code, or 'killed' for a process that outlived SIGKILL's wait
ExitCode = int | str


def executable(spec: blocks.Block) -> Path:
    """``<prefix>/lib/<package>/<executable>``, the path ``ros2 run`` uses."""
    return Path(get_package_prefix(spec.package)) / 'lib' / spec.package / spec.executable


def node_command(spec: blocks.Block, *, param_files: Iterable[Path | str],
                 args: Sequence[str] = ()) -> list[str]:
    """The command line of one process: its executable, ``args``, then the ROS arguments
    (a block's process gets its node name remapped; the composed process holds them all)."""
    cmd = [str(executable(spec)), *args, '--ros-args']
    if spec is not SYSTEM:
        cmd += ['-r', f'__node:={spec.name}']
    for f in param_files:
        cmd += ['--params-file', str(f)]
    return cmd


class ChildProcess:
    """A started process in a session of its own; see the module docstring."""

    def __init__(self, spec: blocks.Block, cmd: Sequence[str], env: Mapping[str, str],
                 log_path: Path, on_line: OnLine | None = None, sched: Sched | None = None,
                 on_status: OnStatus | None = None) -> None:
        self.spec = spec
        self.log_path = log_path
        self._log = open(log_path, 'w')  # noqa: SIM115 - closed in wait()
        status_r, status_w = os.pipe()
        try:
            self.popen = subprocess.Popen(
                cmd, env={**env, node_status.FD_ENV: str(status_w)}, stdin=subprocess.DEVNULL,
                stdout=subprocess.PIPE, stderr=subprocess.STDOUT, start_new_session=True,
                text=True, bufsize=1, pass_fds=(status_w,),
                preexec_fn=sched.apply if sched else None)
        except BaseException:
            os.close(status_r)
            self._log.close()
            raise
        finally:
            os.close(status_w)      # the child holds the write end: EOF when it exits
        self._reader = threading.Thread(target=self._pump, args=(on_line,), daemon=True)
        self._reader.start()
        self._status = threading.Thread(target=self._read_status, args=(status_r, on_status),
                                        daemon=True)
        self._status.start()

    def _pump(self, on_line: OnLine | None) -> None:
        out = self.popen.stdout
        assert out is not None      # stdout=PIPE
        with out:                   # closed at its end (the process's output ended)
            for line in out:
                self._log.write(line)
                self._log.flush()
                if on_line is not None:
                    on_line(line)

    @staticmethod
    def _read_status(fd: int, on_status: OnStatus | None) -> None:
        with os.fdopen(fd, 'rb') as pipe:
            for line in pipe:
                event = node_status.decode(line)
                if event is not None and on_status is not None:
                    on_status(event)

    def alive(self) -> bool:
        return self.popen.poll() is None

    def signal(self, sig: int) -> None:
        if self.alive():
            with contextlib.suppress(ProcessLookupError):
                self.popen.send_signal(sig)

    def wait(self, timeout: float | None) -> int | None:
        """The exit code, or None if the process still runs after ``timeout`` seconds; once
        it has exited, its output and its status have been handled."""
        try:
            code = self.popen.wait(timeout)
        except subprocess.TimeoutExpired:
            return None
        self._reader.join(2.0)
        self._status.join(2.0)
        self._log.close()
        return code

    def tail(self, n: int = 8) -> str:
        try:
            return ''.join(Path(self.log_path).read_text().splitlines(keepends=True)[-n:])
        except OSError:
            return ''


def stop_processes(procs: Iterable[ChildProcess], sig: int = signal.SIGINT,
                   timeout: float = 20.0) -> dict[str, ExitCode]:
    """Signal, wait, escalate; return {name: exit code}."""
    procs = list(procs)
    codes: dict[str, ExitCode] = {}
    for p in procs:
        p.signal(sig)
    for p in procs:
        code: ExitCode | None = p.wait(timeout)
        if code is None:
            p.signal(signal.SIGTERM)
            code = p.wait(3.0)
        if code is None:
            p.signal(signal.SIGKILL)
            code = p.wait(3.0)
            code = 'killed' if code is None else code
        codes[p.spec.name] = code
    return codes
