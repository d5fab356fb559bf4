"""Fast CDR encoding and decoding of the one message type of the control chain.

The nodes exchange ``sensor_msgs/JointState`` 8 times per 1 ms step; building and parsing
rclpy message objects (Python property setters and converters) costs more than the control
law. The nodes therefore subscribe with ``raw=True`` and publish bytes, using these two
functions for the fixed layout of our messages: XCDR1 little-endian, as rclpy's
``serialize_message`` writes it (tests check both directions against rclpy's serializer; only
padding bytes, which rclpy leaves uninitialised, may differ). Only
``sensor_msgs/msg/JointState`` is handled.
"""

import struct
from collections.abc import Callable, Sequence
from operator import itemgetter
from typing import Any

#: bytes-like input of the decoders (what rclpy hands a raw subscription, a bag's payload)
Data = bytes | bytearray | memoryview
#: (sec, nanosec, values) of a fixed-layout message
Decoded = tuple[int, int, tuple[float, ...]]

ENCAP = b'\x00\x01\x00\x00'    # CDR_LE, options 0
_U32 = struct.Struct('<I')
STAMP = struct.Struct('<iI')


def _pad(n: int, a: int) -> int:
    return (-n) % a


def _string(s: str) -> bytes:
    b = s.encode() + b'\x00'
    return _U32.pack(len(b)) + b


class Encoder:
    """The precomputed layout of JointState messages with fixed names and sizes: ``decode``
    here; encoding, which signs each message, in :mod:`eha_common.topics` (a subclass).

    ``tag_len``: ``header.frame_id`` carries a per-message tag of exactly that many ASCII
    bytes (the sample's authentication code, :mod:`eha_common.topics`); 0: an empty frame_id.
    A message is ``ENCAP``, the stamp (``STAMP``), ``_head`` (the frame_id's length), the tag,
    ``_rest`` (its NUL, padding and the names) and the tail (``_tail``: counts and values).
    """

    def __init__(self, names: Sequence[str], n_position: int, n_velocity: int = 0,
                 n_effort: int = 0, tag_len: int = 0) -> None:
        self.tag_len = int(tag_len)
        self._head = _U32.pack(self.tag_len + 1)          # frame_id length incl. NUL
        body = bytearray(b'\x00')                         # the NUL after the tag
        off = 8 + 4 + self.tag_len + 1                    # stamp, length, tag, NUL
        body += b'\x00' * _pad(off, 4)
        body += _U32.pack(len(names))
        for name in names:
            body += b'\x00' * _pad(8 + 4 + self.tag_len + len(body), 4)
            body += _string(name)
        self._rest = bytes(body)
        self._sizes = (n_position, n_velocity, n_effort)
        # offsets relative to the start of the CDR body (after the 4-byte encapsulation)
        off = 8 + 4 + self.tag_len + len(body)
        fmt = '<'
        for n in self._sizes:
            p = _pad(off, 4)
            fmt += f'{p}xI'
            off += p + 4
            if n:
                p = _pad(off, 8)
                fmt += f'{p}x{n}d'
                off += p + 8 * n
        self._tail = struct.Struct(fmt)
        self._tag_at = 4 + 8 + 4
        self._rest_at = self._tag_at + self.tag_len
        self._end = self._rest_at + len(self._rest)
        self.size = self._end + self._tail.size
        # positions of the three counts in the unpacked tail, and of the values
        counts: list[int] = []
        values: list[int] = []
        i = 0
        for n in self._sizes:
            counts.append(i)
            values.extend(range(i + 1, i + 1 + n))
            i += 1 + n
        self._counts: Callable[[tuple[Any, ...]], Any] = itemgetter(*counts)  # -> 3 counts
        self._values: Callable[[tuple[Any, ...]], tuple[float, ...]]
        if len(values) > 1:
            self._values = itemgetter(*values)
        elif values:
            first = values[0]
            self._values = lambda t: (t[first],)
        else:
            self._values = lambda t: ()
        self._blank = b'0' * self.tag_len

    def framed(self, data: Data) -> bool:
        """True if ``data`` has this layout's size, little-endian encapsulation, frame_id
        length, names and padding (the bytes a tag does not cover; the counts and values are
        checked by ``decode``)."""
        return (len(data) == self.size and data[:2] == b'\x00\x01'
                and data[12:16] == self._head and data[self._rest_at:self._end] == self._rest)

    def decode(self, data: Data) -> Decoded | None:
        """(sec, nanosec, values) of a message laid out exactly as this encoder writes it
        (values: position, velocity and effort in order), or None for anything else (other
        names, sizes, tag length, padding or trailing bytes): the caller falls back to
        :func:`decode`."""
        if not self.framed(data):
            return None
        tail = self._tail.unpack_from(data, self._end)
        if self._counts(tail) != self._sizes:
            return None
        sec, nanosec = STAMP.unpack_from(data, 4)
        return sec, nanosec, self._values(tail)

    def unsigned(self, data: bytes) -> bytes:
        """``data`` with its tag replaced by the blank tag (``tag_len`` ASCII '0', what a
        writer without a run key publishes) if it has this layout's frame (``framed``),
        else ``data`` unchanged: the recorded copy of a sample whose tag the recorder has
        checked on receipt (eha_bringup.recorder_node; docs/scale.md, "Bags as rosbag2
        writes them"). Stamp, counts and values are the bytes as they came."""
        if not self.tag_len or not self.framed(data):
            return data
        return b''.join((data[:self._tag_at], self._blank, data[self._rest_at:]))


def decode(data: Data) -> tuple[int, int, list[str], tuple[float, ...], tuple[float, ...],
                              tuple[float, ...]]:
    """(sec, nanosec, names, position, velocity, effort) of a CDR JointState.

    Raises ValueError for data that is not a well-formed little-endian JointState.
    """
    try:
        if bytes(data[:2]) != b'\x00\x01':
            raise ValueError('not little-endian CDR')
        body = memoryview(data)[4:]
        sec, nanosec = STAMP.unpack_from(body, 0)
        off = 8
        (n,) = _U32.unpack_from(body, off)
        off += 4 + n
        off += _pad(off, 4)
        (count,) = _U32.unpack_from(body, off)
        off += 4
        if count > 64:
            raise ValueError('too many names')
        names: list[str] = []
        for _ in range(count):
            off += _pad(off, 4)
            (n,) = _U32.unpack_from(body, off)
            names.append(bytes(body[off + 4:off + 3 + n]).decode())
            off += 4 + n
        arrays: list[tuple[float, ...]] = []
        for _ in range(3):
            off += _pad(off, 4)
            (n,) = _U32.unpack_from(body, off)
            off += 4
            if n > 64:
                raise ValueError('array too long')
            if n:
                off += _pad(off, 8)
                arrays.append(struct.unpack_from(f'<{n}d', body, off))
                off += 8 * n
            else:
                arrays.append(())
        return sec, nanosec, names, arrays[0], arrays[1], arrays[2]
    except (struct.error, UnicodeDecodeError) as exc:
        raise ValueError(f'malformed JointState: {exc}') from None
