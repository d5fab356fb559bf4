"""What a run shows on the console while it runs: its progress line and its processes'
warnings and errors.

- :class:`ProgressLine`: sim time / duration and the speed factor, from the plant's
  structured status (eha_common.status), redrawn in place on a terminal, else one line
  every 5 s;
- :class:`LogEcho`: every process's WARN, ERROR and FATAL lines, at most one per node per
  second (the composed layout's one log is throttled per ``[node]`` tag).
"""

import contextlib
import re
import threading
import time
from collections.abc import Callable
from typing import TextIO

#: a ROS log line: [LEVEL] [stamp] [node]: text
_ROS_LINE = re.compile(r'^\[(DEBUG|INFO|WARN|ERROR|FATAL)\] \[[0-9.]+\] \[([^\]]+)\]')
#: a node's own one-line error outside the ROS logger ("recorder: error: ...")
_PLAIN_ERROR = re.compile(r'(?:^|[\s:\]])(?:error|warning):', re.IGNORECASE)

#: seconds between two progress lines when ``out`` is not a terminal
LINE_PERIOD = 5.0


class ProgressLine:
    """``NAME: sim T / D s, Sx real time`` of a run on ``out``: on a terminal one line
    redrawn in place (:meth:`clear` before anything else is written, :meth:`end` at the
    end); else a line at most every ``LINE_PERIOD`` seconds; nothing if not ``show``.
    ``sim`` [s] and ``speed`` keep the last values reported, shown or not."""

    def __init__(self, out: TextIO, name: str, duration: float = 0.0, show: bool = True,
                 clock: Callable[[], float] = time.monotonic) -> None:
        self.out, self.name, self.duration, self.show, self.clock = \
            out, name, duration, show, clock
        self.tty = show and hasattr(out, 'isatty') and out.isatty()
        self.sim, self.speed = 0.0, 0.0
        self._shown = 0.0
        self._drawn = False

    def update(self, sim: float, speed: float) -> None:
        """The plant reported sim time ``sim`` [s] at ``speed`` times real time."""
        self.sim, self.speed = sim, speed
        if not self.show:
            return
        text = f'{self.name}: sim {sim:6.2f} / {self.duration:g} s, {speed:.2f}x real time'
        if self.tty:
            self.out.write('\r' + text + '   ')
            self.out.flush()
            self._drawn = True
        elif self.clock() - self._shown > LINE_PERIOD:
            self.out.write(text + '\n')
            self._shown = self.clock()

    def clear(self) -> None:
        """Erase the line drawn in place, if any (before another line is written)."""
        if self._drawn:
            self.out.write('\r\033[K')
            self._drawn = False

    def end(self) -> None:
        """The run is over: leave the last line drawn in place."""
        if self.tty:
            self.out.write('\n')


class LogEcho:
    """Echo the WARN, ERROR and FATAL lines of every process to ``out``, at most one line per
    node and ``period``; a node's next echoed line is preceded by the count of its lines
    suppressed meanwhile (:meth:`flush` reports what is still suppressed at the end).

    The node is the ROS log line's ``[node]`` tag (the composed layout's processes share one
    log), else the process's name, which then prefixes the echoed line."""

    def __init__(self, out: TextIO, period: float = 1.0,
                 clock: Callable[[], float] = time.monotonic,
                 before_write: Callable[[], None] | None = None) -> None:
        self.out, self.period, self.clock = out, float(period), clock
        self._before = before_write
        self._lock = threading.Lock()
        self._last: dict[str, float] = {}
        self._suppressed: dict[str, int] = {}
        self.echoed = 0

    def classify(self, process: str, line: str) -> tuple[str, str] | None:
        """(node, text to echo) if ``line`` is a warning or an error, else None."""
        line = line.rstrip('\n')
        m = _ROS_LINE.match(line)
        if m:
            return (m.group(2), line) if m.group(1) in ('WARN', 'ERROR', 'FATAL') else None
        if _PLAIN_ERROR.search(line):
            return process, f'[{process}] {line}'
        return None

    def __call__(self, process: str, line: str) -> None:
        hit = self.classify(process, line)
        if hit is None:
            return
        node, text = hit
        with self._lock:
            now = self.clock()
            last = self._last.get(node)
            if last is not None and now - last < self.period:
                self._suppressed[node] = self._suppressed.get(node, 0) + 1
                return
            self._last[node] = now
            lines = []
            n = self._suppressed.pop(node, 0)
            if n:
                lines.append(f'[{node}] ({n} more warning/error line{"s" * (n != 1)} '
                             f'suppressed)')
            lines.append(text)
            self._write(lines)

    def flush(self) -> None:
        with self._lock:
            lines = [f'[{node}] ({n} more warning/error line{"s" * (n != 1)} suppressed; '
                     f'see the log)' for node, n in self._suppressed.items() if n]
            self._suppressed.clear()
            if lines:
                self._write(lines)

    def _write(self, lines: list[str]) -> None:
        if self._before is not None:
            self._before()
        for text in lines:
            self.out.write(text + '\n')
        self.echoed += len(lines)
        with contextlib.suppress(Exception):
            self.out.flush()
