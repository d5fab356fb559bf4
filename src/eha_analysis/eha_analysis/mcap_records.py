"""The records of an MCAP file (https://mcap.dev/spec) as :class:`eha_analysis.stream.BagStream`
reads them, and the vectorised decoding of the messages in them.

A record is ``opcode u8, length u64, body``; a message record's body is ``channel u16,
sequence u32, log time u64, publish time u64, payload``. The payloads of the nodes' fixed
layout (:mod:`eha_common.cdr`: what every node publishes) are decoded for many messages at
once with numpy (:func:`decode_fixed`); the diagnostics by a short CDR reader
(:func:`diagnostic_statuses`).
"""

from __future__ import annotations

import re
import struct
from collections.abc import Mapping
from typing import Any

import numpy as np
import numpy.typing as npt

from eha_common import topics as node_io

REC = struct.Struct('<BQ')
OP_SCHEMA, OP_CHANNEL, OP_MESSAGE, OP_CHUNK, OP_MESSAGE_INDEX = 0x03, 0x04, 0x05, 0x06, 0x07
MSG_HEAD = 31                  # opcode, length, channel, sequence, log time, publish time

#: byte buffers the readers hand over
Buffer = bytes | bytearray | memoryview
IntArray = npt.NDArray[np.int64]
#: chunk_layout: (size, pad, (word columns, masks, expected words), [(value offset, n)])
Layout = tuple[int, int, tuple[npt.NDArray[np.intp], npt.NDArray[np.uint64],
                               npt.NDArray[np.uint64]], list[tuple[int, int]]]



def chunk_layout(topic: str) -> Layout | None:
    """(size, pad, (word columns, masks, expected words), value offsets [(offset, n)]) of
    the nodes' fixed layout of ``topic`` (eha_common.cdr.Encoder), or None. A message is
    read as the 8-byte words of its ``pad`` preceding bytes (pad + size a multiple of 8)
    and its own; the checks cover the encapsulation, the frame_id's length, the names and
    the counts: every byte but the stamp, the tag, the padding and the values."""
    enc = node_io._CODECS.get(topic)
    if enc is None:
        return None
    checks: list[tuple[int, bytes]] = [(0, b'\x00\x01'), (12, enc._head),
                                       (enc._rest_at, enc._rest)]
    values: list[tuple[int, int]] = []
    off = enc._end
    sizes = iter(enc._sizes)
    for num, code in re.findall(r'(\d*)([xId])', enc._tail.format.lstrip('<')):
        n = int(num) if num else 1
        if code == 'x':
            off += n
        elif code == 'I':
            checks.append((off, struct.pack('<I', next(sizes))))
            off += 4
        else:
            values.append((off, n))
            off += 8 * n
    size: int = enc.size
    pad = -size % 8
    mask, expect = bytearray(pad + size), bytearray(pad + size)
    for o, b in checks:
        mask[pad + o:pad + o + len(b)] = b'\xff' * len(b)
        expect[pad + o:pad + o + len(b)] = b
    m = np.frombuffer(bytes(mask), '<u8')
    cols = np.nonzero(m)[0]
    return size, pad, (cols, m[cols].copy(), np.frombuffer(bytes(expect), '<u8')[cols].copy()), \
        [(pad + off, n) for off, n in values]


class Bytes:
    """A bytes buffer whose runs of ``size`` bytes at many offsets are gathered by numpy in
    one call (a sliding-window view indexed by the offsets: one index per run, not per
    byte, nor a Python slice per run)."""

    def __init__(self, buf: Buffer) -> None:
        self.data = buf
        self._u8 = np.frombuffer(buf, np.uint8)
        self._win: dict[int, npt.NDArray[np.uint8]] = {}

    def rows(self, pos: npt.NDArray[np.integer[Any]], size: int) -> npt.NDArray[np.uint8]:
        """(n, size) uint8: buf[p:p + size] for each p of ``pos``; IndexError past the end."""
        win = self._win.get(size)
        if win is None:
            u8 = self._u8
            win = self._win[size] = np.lib.stride_tricks.as_strided(
                u8, shape=(max(u8.size - size + 1, 0), size), strides=(1, 1), writeable=False)
        out: npt.NDArray[np.uint8] = win[pos]
        return out

    def u64(self, pos: npt.NDArray[np.integer[Any]]) -> npt.NDArray[np.uint64]:
        """The little-endian uint64 at each offset of ``pos``."""
        return self.rows(pos, 8).view('<u8')[:, 0]


def decode_fixed(buf: Bytes, starts: npt.NDArray[np.integer[Any]], layout: Layout
                 ) -> tuple[npt.NDArray[np.bool_], npt.NDArray[np.float64],
                            npt.NDArray[np.float64]]:
    """Vectorized decode of the messages at ``starts`` (payload offsets into the
    :class:`Bytes` ``buf``) that have ``layout``: (ok mask, t [s], values [n, fields]), as
    eha_common.cdr.Encoder.decode reads them one by one."""
    size, pad, (cols, mask, expect), values = layout
    rows = buf.rows(starts - pad, pad + size)               # (n, pad + size), one copy
    ok = (((rows.view('<u8')[:, cols] ^ expect) & mask) == 0).all(axis=1)
    sec = rows[:, pad + 4:pad + 8].copy().view('<i4')[:, 0].astype(np.int64)
    nsec = rows[:, pad + 8:pad + 12].copy().view('<u4')[:, 0].astype(np.int64)
    t = (sec * 1_000_000_000 + nsec).astype(np.float64) / 1e9
    fields = [rows[:, off:off + 8 * n].copy().view('<f8') for off, n in values]
    return ok, t, np.concatenate(fields, axis=1) if len(fields) > 1 else fields[0]


_U32 = struct.Struct('<I')


def _cdr_string(raw: Buffer, pos: int) -> tuple[str, int]:
    """(text, end) of the CDR string at ``pos`` (aligned to 4 from the body's start)."""
    pos += -(pos - 4) % 4
    (n,) = _U32.unpack_from(raw, pos)
    pos += 4
    if n == 0 or pos + n > len(raw) or raw[pos + n - 1] != 0:
        raise ValueError('not a CDR string')
    return bytes(raw[pos:pos + n - 1]).decode(), pos + n


def diagnostic_statuses(raw: Buffer) -> list[tuple[str, list[tuple[str, str]]]] | None:
    """[(name, [(key, value)])] of a diagnostic_msgs/DiagnosticArray in little-endian CDR
    (header, then per status: level, name, message, hardware_id, values), or None wherever
    this short reader is not sure (another encapsulation, more than 3 trailing bytes,
    anything malformed): the caller then decodes with rosbags, whose values these are
    (tested). The diagnostics are most of the messages a recording has besides the
    samples; rosbags' typestore alone takes 0.5 s to build."""
    try:
        if raw[:2] != b'\x00\x01':
            return None
        _frame, pos = _cdr_string(raw, 12)
        pos += -(pos - 4) % 4
        (count,) = _U32.unpack_from(raw, pos)
        pos += 4
        out: list[tuple[str, list[tuple[str, str]]]] = []
        for _ in range(count):
            if pos >= len(raw):
                return None
            pos += 1                                    # level (octet)
            name, pos = _cdr_string(raw, pos)
            _msg, pos = _cdr_string(raw, pos)
            _hw, pos = _cdr_string(raw, pos)
            pos += -(pos - 4) % 4
            (nkv,) = _U32.unpack_from(raw, pos)
            pos += 4
            kvs: list[tuple[str, str]] = []
            for _ in range(nkv):
                key, pos = _cdr_string(raw, pos)
                value, pos = _cdr_string(raw, pos)
                kvs.append((key, value))
            out.append((name, kvs))
    except (struct.error, ValueError, IndexError):
        return None
    return out if len(raw) - pos <= 3 else None



def meta_record(op: int, buf: Buffer, pos: int, end: int, schemas: dict[int, str],
                channels: dict[int, tuple[str, int]]) -> None:
    """A schema or channel record at ``pos`` of ``buf`` into ``schemas`` {id: type name} or
    ``channels`` {id: (topic, schema id)}."""
    if op == OP_SCHEMA:
        sid, n = struct.unpack_from('<HI', buf, pos)
        schemas[sid] = bytes(buf[pos + 6:pos + 6 + n]).decode()
    else:
        cid, sid, n = struct.unpack_from('<HHI', buf, pos)
        topic = bytes(buf[pos + 8:pos + 8 + n]).decode()
        channels[cid] = (topic, sid)


def message_index(records: Buffer, index: Mapping[int, Buffer],
                  channels: Mapping[int, Any]
                  ) -> tuple[dict[int, IntArray], Bytes] | None:
    """{channel: (n, 3) [payload start, length, log time]} from the chunk's message
    indexes (file order), or None when they do not cover every record of the chunk
    (a chunk whose indexes a crash cut off, or one that also holds channel records)."""
    buf = np.frombuffer(records, np.uint8)
    cids: list[int] = []
    parts: list[IntArray] = []
    for cid, body in index.items():
        if cid not in channels or len(body) < 4:
            return None
        (nbytes,) = struct.unpack_from('<I', body, 0)
        pairs = np.frombuffer(body, '<u8', count=nbytes // 8, offset=4).reshape(-1, 2)
        offs = pairs[:, 1].astype(np.int64)
        if offs.size and (offs.max() + 9 > len(records) or offs.min() < 0):
            return None
        cids.append(cid)
        parts.append(np.sort(offs))
    if not parts:
        return None
    offs = np.concatenate(parts)
    if offs.size and (buf[offs] != OP_MESSAGE).any():
        return None
    words = Bytes(records)
    head = words.rows(offs + 1, 22)             # record length u64, ..., log time u64
    lens = head[:, :8].copy().view('<u8')[:, 0].astype(np.int64)
    if int((lens + 9).sum()) != len(records):
        return None
    logs = head[:, 14:22].copy().view('<u8')[:, 0].astype(np.int64)
    info = np.stack((offs + MSG_HEAD, lens - 22, logs), axis=1)
    ends = np.cumsum([p.size for p in parts])
    per = dict(zip(cids, np.split(info, ends[:-1]), strict=True))
    return per, words
