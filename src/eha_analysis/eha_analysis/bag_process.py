"""The recorder's bag writing in a process of its own (the composed layout's recorder).

In the composed layout the recorder shares its process, and so its one Python thread (the
GIL), with the control chain; serializing, signing and writing ten samples a step cost that
thread about as much as the chain itself. :class:`BagProcess` moves them to a child process
(the second core): the recorder hands it, every batch, the in-process samples as they were
published (topic, stamp, values: flat arrays, a few bytes each) and the samples it took from
DDS as raw CDR; the child encodes the in-process ones exactly as their writers would have
(eha_common.topics) with the blank tag every recorded sample keeps (docs/scale.md), writes
everything in order with :class:`eha_analysis.bag_writer.BagWriter` and answers each batch with the
number of messages it holds per topic, which is what the recorder acknowledges to the plant
(so lockstep stays lossless by construction: the plant never runs more than the recorder
window ahead of what the child holds).

Same interface as the BagWriter it wraps (``connections``, ``write``, ``write_batch``,
``counts``, ``maybe_flush``, ``close``, ``error``), plus :meth:`BagProcess.add_sample` for an
in-process sample. Crash tolerance is the BagWriter's; in addition, if the parent dies
(SIGKILL), the child sees the end of its input and closes the bag, which is then finalized.
A write error in the child (disk full) becomes one :class:`~eha_analysis.bag.BagError` in
the parent at its next call, with the child's message. No ROS imports.

Frames: an unsigned 64-bit length and a pickle, both ways (stdin / stdout of the child).
"""

import os
import pickle
import select
import struct
import subprocess
import sys
import time
from array import array
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from typing import IO, Any, NoReturn

from eha_analysis.bag import BagError
from eha_analysis.bag_writer import BagWriter, offered_yaml
from eha_common import topics as T

_LEN = struct.Struct('<Q')


def _send(stream: IO[bytes], obj: object) -> None:
    data = pickle.dumps(obj, protocol=pickle.HIGHEST_PROTOCOL)
    stream.write(_LEN.pack(len(data)) + data)
    stream.flush()


def _recv(stream: IO[bytes]) -> Any:
    head = stream.read(_LEN.size)
    if len(head) < _LEN.size:
        return None
    (n,) = _LEN.unpack(head)
    data = stream.read(n)
    if len(data) < n:
        return None
    return pickle.loads(data)


class _Conn:
    """What the recorder needs of a connection here: its topic."""

    def __init__(self, index: int, topic: str) -> None:
        self.id = index
        self.topic = topic


class BagProcess:
    """A BagWriter in a child process (see the module docstring)."""

    def __init__(self, path: str | Path, topics: Iterable[tuple[str, str]], *,
                 qos: Mapping[str, Any] | None = None, flush_period: float = 0.25,
                 custom_data: Mapping[str, Any] | None = None, timeout: float = 30.0) -> None:
        self.path = path
        types = dict(topics)
        self.topics = list(types)
        self._index = {t: i for i, t in enumerate(self.topics)}
        self.connections = {t: _Conn(i, t) for i, t in enumerate(self.topics)}
        offered = {t: offered_yaml(p) for t, p in (qos or {}).items() if p is not None}
        self._proc = subprocess.Popen(
            [sys.executable, '-m', 'eha_analysis.bag_process'], stdin=subprocess.PIPE,
            stdout=subprocess.PIPE, close_fds=True)
        assert self._proc.stdin is not None and self._proc.stdout is not None   # PIPE
        self._stdin: IO[bytes] = self._proc.stdin
        self._stdout: IO[bytes] = self._proc.stdout
        self._error: BagError | None = None
        self._closed = False
        self._counts = [0] * len(self.topics)
        self._last_log = 0              # the log time of the last batch sent [ns]
        self._inbox = b''
        self._reset()
        _send(self._stdin, ('open', str(path), types, offered, float(flush_period),
                                 dict(custom_data or {})))
        reply = self._wait_reply(timeout)
        if reply is None or reply[0] != 'ok':
            self._proc.kill()
            self._proc.wait()
            raise BagError(reply[1] if reply else f'{path}: the bag writer process did not '
                           f'start')
        os.set_blocking(self._stdout.fileno(), False)

    def _reset(self) -> None:
        self._order = array('h')        # per item: topic index (in-process) or -1-index (raw)
        self._ns = array('q')
        self._values = array('d')
        self._raw: list[bytes] = []

    # -- feeding ---------------------------------------------------------------------------
    def add_sample(self, topic: str, ns: int, values: Iterable[float]) -> None:
        """An in-process sample of ``topic`` stamped ``ns`` with ``values`` (floats)."""
        self._order.append(self._index[topic])
        self._ns.append(ns)
        self._values.extend(values)

    def write_batch(self, items: Iterable[tuple[Any, bytes]], log_time_ns: int) -> int:
        """Raw (connection, CDR bytes) pairs, then send everything pending as one batch
        received at ``log_time_ns``; -> the number of messages sent (in-process included)."""
        for conn, data in items:
            self._order.append(-1 - conn.id)
            self._raw.append(data)
        return self.send(log_time_ns)

    def write(self, connection: Any, log_time_ns: int, data: bytes) -> None:
        """One raw message (and what is pending), as BagWriter.write."""
        self.write_batch(((connection, data),), log_time_ns)

    def send(self, log_time_ns: int) -> int:
        """Hand what is pending to the child (one frame); -> the number of messages."""
        self._check()
        n = len(self._order)
        if not n:
            return 0
        self._last_log = int(log_time_ns)
        batch = ('batch', self._last_log, self._order.tobytes(), self._ns.tobytes(),
                 self._values.tobytes(), self._raw)
        self._reset()
        try:
            _send(self._stdin, batch)
        except (BrokenPipeError, OSError) as exc:
            self._stopped(exc)
        return n

    # -- replies ---------------------------------------------------------------------------
    def _wait_reply(self, timeout: float) -> Any:
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            r, _, _ = select.select([self._stdout], [], [], max(0.0, end - time.monotonic()))
            if r:
                return _recv(self._stdout)
        return None

    def _poll(self) -> None:
        """Read the child's replies so far (non-blocking). Replies read before the end of
        its output are taken first: an error it sent before ending is the error."""
        ended = False
        try:
            while True:
                chunk = os.read(self._stdout.fileno(), 65536)
                if not chunk:
                    ended = True
                    break
                self._inbox += chunk
        except BlockingIOError:
            pass
        while len(self._inbox) >= _LEN.size:
            (n,) = _LEN.unpack_from(self._inbox)
            if len(self._inbox) < _LEN.size + n:
                break
            reply = pickle.loads(self._inbox[_LEN.size:_LEN.size + n])
            self._inbox = self._inbox[_LEN.size + n:]
            self._take(reply)
        if ended and self._error is None and not self._closed:
            self._fail(f'{self.path}: the bag writer process ended unexpectedly '
                       f'(exit code {self._proc.poll()})')

    def _stopped(self, exc: BaseException, timeout: float = 5.0) -> NoReturn:
        """The pipe to the child broke (``exc``): the child ended. The cause is the error
        it sent before ending (disk full), if it sent one, read here to the end of its
        output; else the broken pipe itself. Always raises."""
        if self._error is None:
            try:
                self._proc.wait(timeout=timeout)
            except subprocess.TimeoutExpired:
                pass
            os.set_blocking(self._stdout.fileno(), False)
            try:
                self._poll()
            except OSError:
                pass
        self._fail(f'{self.path}: the bag writer process stopped ({exc})')

    def _take(self, reply: Sequence[Any]) -> bool:
        """One reply of the child: its counts ('held', 'closed') or its error; True once the
        bag is closed."""
        if reply[0] in ('held', 'closed'):
            self._counts = list(reply[1])
        elif reply[0] == 'error':
            self._fail(reply[1])
        return bool(reply[0] == 'closed')

    def _fail(self, text: str) -> NoReturn:
        if self._error is None:
            self._error = BagError(text)
        raise self._error

    def _check(self) -> None:
        if self._error is not None:
            raise self._error

    @property
    def error(self) -> BagError | None:
        return self._error

    def counts(self) -> dict[str, int]:
        """Messages per topic the child holds (acknowledged)."""
        if self._error is None and not self._closed:
            self._poll()
        return dict(zip(self.topics, self._counts, strict=True))

    def maybe_flush(self) -> None:
        """The child flushes on its own schedule; here: collect its replies."""
        if self._error is None and not self._closed:
            self._poll()

    def close(self, timeout: float = 60.0) -> None:
        """Send what is pending, let the child finalize the bag, wait for it."""
        if self._closed:
            return
        try:
            if self._error is None:
                self.send(self._last_log)     # normally nothing: the recorder drained
                os.set_blocking(self._stdout.fileno(), True)
                _send(self._stdin, ('close',))
                end = time.monotonic() + timeout
                while time.monotonic() < end:
                    reply = _recv(self._stdout)
                    if reply is None:
                        self._fail(f'{self.path}: the bag writer process ended before '
                                   f'closing the bag')
                    if self._take(reply):
                        break
        except (BrokenPipeError, OSError) as exc:
            self._stopped(exc)
        finally:
            self._closed = True
            try:
                self._stdin.close()
            except OSError:
                pass
            try:
                self._proc.wait(timeout=10)
            except subprocess.TimeoutExpired:
                self._proc.kill()
                self._proc.wait()


# ------------------------------------------------------------------------------- the child

def child(stdin: IO[bytes], stdout: IO[bytes]) -> int:
    """Serve one bag: open, batches, close (or the end of the input: close)."""
    msg = _recv(stdin)
    if msg is None or msg[0] != 'open':
        return 1
    _, path, topics, offered, flush_period, custom_data = msg
    try:
        writer = BagWriter(path, topics, qos=offered, flush_period=flush_period,
                           custom_data=custom_data)
    except BagError as exc:
        _send(stdout, ('error', str(exc)))
        return 2
    _send(stdout, ('ok',))
    order_topics = list(topics)
    conns = [writer.connections[t] for t in order_topics]
    key = None      # the bag keeps the blank tag, as the recorder does (recorder_node)
    sizes = [len(T.FIELDS.get(t, ())) for t in order_topics]   # values of a sampled topic

    def held() -> tuple[int, ...]:
        counts = writer.counts()
        return tuple(counts[t] for t in order_topics)
    try:
        while True:
            msg = _recv(stdin)
            if msg is None or msg[0] == 'close':
                writer.close()
                _send(stdout, ('closed', held()))
                return 0
            _, log_time, order, ns, values, raw = msg
            order = array('h', order)
            ns = array('q', ns)
            values = array('d', values)
            items = []
            i = j = r = 0
            for idx in order:
                if idx >= 0:
                    n = sizes[idx]
                    items.append((conns[idx], T.encode_at(order_topics[idx], ns[i],
                                                          tuple(values[j:j + n]), key)))
                    i += 1
                    j += n
                else:
                    items.append((conns[-1 - idx], raw[r]))
                    r += 1
            writer.write_batch(items, log_time)
            writer.maybe_flush()
            _send(stdout, ('held', held()))
    except BagError as exc:
        try:
            _send(stdout, ('error', str(exc)))
        except OSError:
            pass
        try:
            writer.close()
        except BagError:
            pass
        return 1
    except (BrokenPipeError, KeyboardInterrupt):
        writer.close()
        return 0


if __name__ == '__main__':
    import signal
    # the parent's SIGINT (Ctrl-C in the terminal) is the parent's to handle: the child ends
    # when its input ends or the parent says close
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    sys.exit(child(sys.stdin.buffer, sys.stdout.buffer))
