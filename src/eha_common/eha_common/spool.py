"""Local recording for the ``processes`` layout: every node process appends what it publishes
to a spool file of its own, and the recorder merges the files into the bag (no ROS).

Why: a recorder that subscribes to every sampled topic takes eight more deliveries per 1 kHz
step between processes (each 50-100 us of CPU at both ends on the 2-core machine,
bench/bench_delivery.py), and in real time it loses whatever its readers' histories cannot
hold while it lags. A spool is lossless by construction: the writer appends the very bytes
it publishes (serialized and signed, eha_common.topics) to a buffered file, a few
microseconds a sample, and the recorder, which may lag at a low priority, reads the files as
they grow and catches up at the end. The node's memory stays flat (the data is on disk).

File: records of ``RECORD`` (topic index into ``TOPICS``, log time [ns], payload length)
followed by the payload (the CDR message). The log time is the sample's stamp in lockstep
(sim time, as the recorder's /clock-driven clock) and the system time of the publication in
real time (as the recorder's receive time). Each file is in log-time order. A writer that
closes its file ends it with one ``END`` record whose payload is ``COUNTS``: how many samples
of each topic it wrote, so the recorder can tell a sample it lost from one that was never
published (a period a real-time node skipped); a file without it is from a writer that died.
"""

import os
import struct
from pathlib import Path
from typing import BinaryIO

from eha_common import cdr
from eha_common import topics as T

#: a spool record: (topic, log time [ns], CDR payload)
Record = tuple[str, int, bytes]

#: the topics a spool can hold (their index is what a record stores)
TOPICS = (*T.SAMPLED_TOPICS, T.CLOCK)
INDEX = {t: i for i, t in enumerate(TOPICS)}
RECORD = struct.Struct('<HqI')
SUFFIX = '.spool'
#: the topic index of the closing record (its payload: COUNTS, one count per topic in TOPICS)
END = 0xFFFF
COUNTS = struct.Struct('<' + 'Q' * len(TOPICS))
#: bytes a writer buffers before it writes them to the file (a few times per second per
#: process at 1 kHz; the recorder never waits for them: it reads what is there)
BUFFER = 16384


def path_of(spool_dir: str | os.PathLike[str], node_name: str) -> Path:
    return Path(spool_dir) / f'{node_name}{SUFFIX}'


def clock_message(ns: int) -> bytes:
    """The CDR of a ``rosgraph_msgs/Clock`` at ``ns`` [ns] (what rclpy serializes)."""
    return cdr.ENCAP + cdr.STAMP.pack(*divmod(int(ns), 1_000_000_000))


class SpoolWriter:
    """Appends (topic, log time, CDR) records to ``path`` (created; an existing file is
    refused: every run has its own spool directory)."""

    def __init__(self, path: str | os.PathLike[str]) -> None:
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        fd = os.open(self.path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o644)
        self._file: BinaryIO | None = os.fdopen(fd, 'wb', buffering=BUFFER)
        self._pack = RECORD.pack
        self.count = 0
        self.counts = [0] * len(TOPICS)     # samples written, per topic index
        self.error: str | None = None

    def add(self, topic: str, log_ns: int, data: bytes) -> None:
        if self._file is None:
            return
        index = INDEX[topic]
        try:
            self._file.write(self._pack(index, log_ns, len(data)) + data)
        except OSError as exc:           # disk full: the recorder reports the gap
            self.error = f'{self.path}: {exc.strerror or exc}'
            self.close()
            return
        self.count += 1
        self.counts[index] += 1

    def close(self) -> None:
        """Close the file, ended by the END record (not after a write error: what the file
        holds is then less than the counts, and the recorder reports the writer's error)."""
        if self._file is not None:
            f, self._file = self._file, None
            try:
                if self.error is None:
                    f.write(self._pack(END, 0, COUNTS.size) + COUNTS.pack(*self.counts))
                f.close()
            except OSError as exc:
                self.error = self.error or f'{self.path}: {exc.strerror or exc}'


class SpoolReader:
    """Reads the complete records of a spool file as it grows (``read``: what was added since
    the last call)."""

    def __init__(self, path: str | os.PathLike[str]) -> None:
        self.path = Path(path)
        self._fd: int | None = None
        self._buf = b''
        self.count = 0
        self.last_ns: int | None = None
        #: {topic: samples the writer wrote} once its END record was read (None before)
        self.published: dict[str, int] | None = None

    def read(self, limit: int = 1 << 20) -> list[Record]:
        """[(topic, log ns, data)] appended since the last call (at most about ``limit``
        bytes)."""
        if self._fd is None:
            try:
                self._fd = os.open(self.path, os.O_RDONLY)
            except FileNotFoundError:
                return []
        chunk = os.read(self._fd, limit)
        if not chunk:
            return []
        buf = self._buf + chunk if self._buf else chunk
        out: list[Record] = []
        pos, n, size, unpack = 0, len(buf), RECORD.size, RECORD.unpack_from
        while pos + size <= n:
            index, ns, length = unpack(buf, pos)
            end = pos + size + length
            if end > n:
                break
            if index == END:
                if length == COUNTS.size:
                    self.published = {t: c for t, c in zip(
                        TOPICS, COUNTS.unpack_from(buf, pos + size), strict=True) if c}
            else:
                out.append((TOPICS[index], ns, buf[pos + size:end]))
            pos = end
        self._buf = buf[pos:]
        if out:
            self.count += len(out)
            self.last_ns = out[-1][1]
        return out

    def close(self) -> None:
        if self._fd is not None:
            os.close(self._fd)
            self._fd = None


class SpoolMerge:
    """The records of several growing spool files in one log-time order: ``poll`` returns
    those no file can still precede (up to the oldest newest record among the files still
    growing), ``rest`` everything left once the writers have finished.

    A file that has not grown for ``idle`` polls (a writer that died or publishes nothing)
    no longer holds the others back."""

    #: how far [ns of log time] a file is read past the slowest one (poll)
    ahead = 200_000_000
    #: bytes read from one file per call
    read_bytes = 1 << 20

    def __init__(self, spool_dir: str | os.PathLike[str], idle: int = 20) -> None:
        self.dir = Path(spool_dir)
        self.readers: dict[Path, SpoolReader] = {}
        self._pending: list[Record] = []
        self._quiet: dict[Path, int] = {}
        self.idle = idle

    def _scan(self) -> None:
        if self.dir.is_dir():
            for p in sorted(self.dir.glob(f'*{SUFFIX}')):
                if p not in self.readers:
                    self.readers[p] = SpoolReader(p)
                    self._quiet[p] = 0

    def _read_all(self, ahead: int | None = None) -> None:
        """Read what the files hold; with ``ahead`` [ns], a file is read only while its
        newest record is at most that far past the oldest newest record of the files still
        growing (a recorder that lags reads the files in step: what it holds in memory
        stays bounded, not the whole lag of the fast files)."""
        self._scan()
        mark = self._mark()
        got: list[Record] = []
        for p, r in self.readers.items():
            if ahead is not None and mark is not None and r.last_ns is not None \
                    and r.last_ns > mark + ahead:
                continue
            new = r.read(self.read_bytes)
            self._quiet[p] = 0 if new else self._quiet[p] + 1
            got.extend(new)
        if got:
            self._pending.extend(got)
            self._pending.sort(key=_log_ns)

    def _mark(self) -> int | None:
        """The oldest newest record among the files still growing (None: none yet)."""
        marks = [r.last_ns for p, r in self.readers.items()
                 if r.last_ns is not None and self._quiet[p] < self.idle]
        return min(marks) if marks else None

    def poll(self) -> list[Record]:
        self._read_all(ahead=self.ahead)
        mark = self._mark()
        if mark is None or not self._pending:
            return []
        pending = self._pending
        i = 0
        n = len(pending)
        # pending is sorted: the first records up to the mark go out
        lo, hi = 0, n
        while lo < hi:
            mid = (lo + hi) // 2
            if pending[mid][1] <= mark:
                lo = mid + 1
            else:
                hi = mid
        i = lo
        out, self._pending = pending[:i], pending[i:]
        return out

    def rest(self) -> list[Record]:
        """Everything not returned yet (the writers have closed their files)."""
        while True:
            before = sum(r.count for r in self.readers.values())
            self._read_all()
            if sum(r.count for r in self.readers.values()) == before:
                break
        out, self._pending = self._pending, []
        return out

    def files(self) -> list[Path]:
        return list(self.readers)

    def published(self) -> dict[str, int] | None:
        """{topic: samples the writers wrote}, summed over the files, once every file has
        its END record (after ``rest``); None if one has not (a writer died or failed)."""
        if any(r.published is None for r in self.readers.values()):
            return None
        out: dict[str, int] = {}
        for r in self.readers.values():
            for t, c in (r.published or {}).items():
                out[t] = out.get(t, 0) + c
        return out

    def close(self) -> None:
        for r in self.readers.values():
            r.close()


def _log_ns(record: Record) -> int:
    return record[1]
