"""A lean MCAP writer for the recorder's hot path (MCAP format version 0, https://mcap.dev/spec).

It writes exactly the bytes the ``mcap`` package's ``mcap.writer.Writer`` writes with
``compression=CompressionType.NONE`` and its other defaults (chunked, message indexes, CRCs of
chunks and summary, no data-section CRC, every summary group and its summary offset), for the
same calls: ``test/recording/test_bag_formats.py`` checks that byte for byte. It is several
times cheaper per message (one ``struct`` pack per message, one ``join`` per chunk, the
message indexes packed in one call), and takes a batch of messages in one call
(:meth:`McapWriter.add_messages`), which is how the recorder writes.

Measured (``python -m eha_analysis.mcap_writer``): about 0.6 us per message against
3.3-3.8 us for ``mcap.writer.Writer.add_message``, and a chunk of 2000 messages closes in
well under a millisecond instead of about 3 ms.

Chunk compression (``compression='zstd'``): each chunk's records are one zstd frame (with
its content size), the chunk record says ``zstd`` and both sizes, the chunk index the
compressed and the uncompressed size (MCAP spec). ``level`` is the zstd level, as the mcap
C++ writer (rosbag2's MCAP storage) maps its ``CompressionLevel``: ``ZSTD_FAST_LEVEL`` (-5,
``Fastest``) is what rosbag2's storage preset ``zstd_fast`` writes, ``ZSTD_DEFAULT_LEVEL``
(1, ``Default``) what it writes with ``compressionLevel: Default`` in its storage config
(the bags' level: eha_analysis.bag); at level 3 the bytes are those of
``mcap.writer.Writer(compression=CompressionType.ZSTD)`` (tested). Unlike ``zstd_fast``
(``noChunkCRC``), the chunk keeps the CRC of its uncompressed records: the crash-tolerant
reader and ``mcap`` check it.

``message_index=False`` leaves the message indexes out (rosbag2's ``noMessageIndex``; the
chunk indexes stay): 16 bytes per message less, but rosbags (0.11) then reads no message of
the file (it finds a channel's chunks through them) and ``ros2 bag play`` cannot read in
log-time order, so the bags keep them (docs/scale.md, "Bags as rosbag2 writes them").
"""

import struct
import zlib
from collections.abc import Callable, Iterable, Mapping, Sequence
from typing import BinaryIO

import zstandard

#: a message payload as the writer takes it
Payload = bytes | bytearray | memoryview

MAGIC = b'\x89MCAP0\r\n'
OP_HEADER, OP_FOOTER, OP_SCHEMA, OP_CHANNEL, OP_MESSAGE = 0x01, 0x02, 0x03, 0x04, 0x05
OP_CHUNK, OP_MESSAGE_INDEX, OP_CHUNK_INDEX = 0x06, 0x07, 0x08
OP_ATTACHMENT_INDEX, OP_STATISTICS, OP_METADATA_INDEX = 0x0A, 0x0B, 0x0D
OP_SUMMARY_OFFSET, OP_DATA_END = 0x0E, 0x0F

_REC = struct.Struct('<BQ')
_MSG = struct.Struct('<BQHIQQ')         # opcode, length, channel, sequence, log, publish time
_MSG_HEAD = _MSG.size                   # 31 bytes before the payload
_U16, _U32, _U64 = struct.Struct('<H'), struct.Struct('<I'), struct.Struct('<Q')
#: rosbag2's storage preset zstd_fast: zstd at mcap's CompressionLevel::Fastest
ZSTD_FAST_LEVEL = -5
#: zstd at mcap's CompressionLevel::Default (zstd_fast with compressionLevel: Default)
ZSTD_DEFAULT_LEVEL = 1
COMPRESSIONS = ('', 'zstd')


def _string(text: str) -> bytes:
    data = text.encode()
    return _U32.pack(len(data)) + data


def _record(opcode: int, body: bytes) -> bytes:
    return _REC.pack(opcode, len(body)) + body


def _string_map(items: Iterable[tuple[str, str]]) -> bytes:
    body = b''.join(_string(k) + _string(v) for k, v in items)
    return _U32.pack(len(body)) + body


def _id_map(items: Iterable[tuple[int, int]]) -> bytes:
    """Map<uint16, uint64> (channel message counts, message index offsets)."""
    pairs = list(items)
    return _U32.pack(10 * len(pairs)) + b''.join(struct.pack('<HQ', k, v) for k, v in pairs)


def _widen(lo: int, hi: int, t: int, empty: bool) -> tuple[int, int]:
    """A [lo, hi] time range widened to t (or [t, t] if it holds nothing yet)."""
    return (t, t) if empty else (min(lo, t), max(hi, t))


class McapWriter:
    """Chunked MCAP to a binary ``stream`` (an open file): ``start``, ``register_schema``,
    ``register_channel``, ``add_message(s)``, ``flush`` (close the pending chunk and push it
    to the OS), ``finish`` (summary and footer; the stream stays open). ``chunk_size``: a
    chunk closes once its records exceed this many bytes; ``compression``: '' (none) or
    'zstd' at zstd ``level`` (default: rosbag2's zstd_fast); ``message_index``: write the
    message indexes after each chunk (the module docstring)."""

    def __init__(self, stream: BinaryIO, chunk_size: int = 1024 * 1024, compression: str = '',
                 level: int | None = None, message_index: bool = True) -> None:
        if compression not in COMPRESSIONS:
            raise ValueError(f'chunk compression {compression!r}: not one of '
                             f'{", ".join(map(repr, COMPRESSIONS))}')
        self._compression = compression
        self._compress: Callable[[bytes], bytes] | None = None
        if compression == 'zstd':
            self._compress = zstandard.ZstdCompressor(
                level=ZSTD_FAST_LEVEL if level is None else int(level)).compress
        self._message_index = bool(message_index)
        self._stream = stream
        self._chunk_size = int(chunk_size)
        self._schemas: list[bytes] = []         # records
        self._channels: list[bytes] = []
        self._chunk_indexes: list[bytes] = []
        self._counts: dict[int, int] = {}       # channel id -> messages, in first-message order
        self._message_count = 0
        self._first = 0                 # message log time range of the file
        self._last = 0
        self._chunk_count = 0
        self._reset_chunk()

    def _reset_chunk(self) -> None:
        self._parts: list[Payload] = []
        self._size = 0
        self._index: dict[int, list[int]] = {}  # channel id -> [log time, offset, ...]
        self._n = 0
        self._start = 0
        self._end = 0

    def start(self, profile: str = '', library: str = '') -> None:
        self._stream.write(MAGIC + _record(OP_HEADER, _string(profile) + _string(library)))

    def _add_record(self, record: bytes) -> None:
        self._parts.append(record)
        self._size += len(record)

    def register_schema(self, name: str, encoding: str, data: Payload) -> int:
        sid = len(self._schemas) + 1
        record = _record(OP_SCHEMA, _U16.pack(sid) + _string(name) + _string(encoding)
                         + _U32.pack(len(data)) + bytes(data))
        self._schemas.append(record)
        self._add_record(record)
        return sid

    def register_channel(self, topic: str, message_encoding: str, schema_id: int,
                         metadata: Mapping[str, str] | None = None) -> int:
        cid = len(self._channels) + 1
        record = _record(OP_CHANNEL, _U16.pack(cid) + _U16.pack(schema_id) + _string(topic)
                         + _string(message_encoding)
                         + _string_map((metadata or {}).items()))
        self._channels.append(record)
        self._add_record(record)
        return cid

    def add_message(self, channel_id: int, log_time: int, data: Payload, publish_time: int,
                    sequence: int = 0) -> None:
        self.add_messages(((channel_id, data),), log_time, sequence, publish_time)

    def add_messages(self, items: Sequence[tuple[int, Payload]], log_time: int,
                     first_sequence: int | None = 0, publish_time: int | None = None) -> None:
        """Append (channel id, payload) pairs, all logged (and published, unless given) at
        ``log_time`` [ns], with sequence numbers from ``first_sequence`` on (None: every
        sequence 0, as rosbag2's MCAP storage writes them)."""
        publish_time = log_time if publish_time is None else publish_time
        parts = self._parts
        index = self._index if self._message_index else None
        counts = self._counts
        pack = _MSG.pack
        seq, step = (0, 0) if first_sequence is None else (first_sequence, 1)
        if not items:
            return
        # one log time for the batch: the file's and the chunk's time ranges widen once
        self._first, self._last = _widen(self._first, self._last, log_time,
                                         not self._message_count)
        self._start, self._end = _widen(self._start, self._end, log_time, not self._n)
        for cid, data in items:
            if index is not None:
                entry = index.get(cid)
                if entry is None:
                    entry = index[cid] = []
                entry.append(log_time)
                entry.append(self._size)
            counts[cid] = counts.get(cid, 0) + 1
            parts.append(pack(OP_MESSAGE, 22 + len(data), cid, seq & 0xFFFFFFFF, log_time,
                              publish_time))
            parts.append(data)
            self._size += _MSG_HEAD + len(data)
            self._n += 1
            self._message_count += 1
            seq += step
            if self._size > self._chunk_size:
                self._finalize_chunk()
                parts = self._parts
                if index is not None:
                    index = self._index
                self._start = self._end = log_time     # the next chunk's first message

    def _finalize_chunk(self) -> None:
        if not self._n:
            return
        self._chunk_count += 1
        data = b''.join(self._parts)
        size = len(data)
        crc = zlib.crc32(data)
        if self._compress is not None:
            data = self._compress(data)
        stored = len(data)
        stream = self._stream
        chunk_start = stream.tell()
        head = struct.pack('<QQQI', self._start, self._end, size, crc) + \
            _string(self._compression) + _U64.pack(stored)
        stream.write(_REC.pack(OP_CHUNK, len(head) + stored))
        stream.write(head)
        stream.write(data)
        chunk_length = _REC.size + len(head) + stored
        offsets: list[tuple[int, int]] = []
        records: list[bytes] = []
        at = chunk_start + chunk_length
        for cid, flat in self._index.items():
            offsets.append((cid, at))
            body = struct.pack(f'<HI{len(flat)}Q', cid, 8 * len(flat), *flat)
            records.append(_REC.pack(OP_MESSAGE_INDEX, len(body)) + body)
            at += _REC.size + len(body)
        index_bytes = b''.join(records)
        stream.write(index_bytes)
        self._chunk_indexes.append(_record(
            OP_CHUNK_INDEX, struct.pack('<QQQQ', self._start, self._end, chunk_start,
                                        chunk_length)
            + _id_map(offsets) + _U64.pack(len(index_bytes)) + _string(self._compression)
            + struct.pack('<QQ', stored, size)))
        self._reset_chunk()

    def flush(self) -> None:
        """Close the pending chunk (if it holds a message) and flush the stream."""
        self._finalize_chunk()
        self._stream.flush()

    def finish(self) -> None:
        """Data end, summary (schemas, channels, statistics, chunk indexes, the empty
        attachment and metadata index groups, summary offsets) and footer."""
        self._finalize_chunk()
        stream = self._stream
        stream.write(_record(OP_DATA_END, _U32.pack(0)))
        summary_start = stream.tell()
        statistics = _record(OP_STATISTICS, struct.pack(
            '<QHIIIIQQ', self._message_count, len(self._schemas), len(self._channels), 0, 0,
            self._chunk_count, self._first, self._last) + _id_map(self._counts.items()))
        groups = [(OP_SCHEMA, self._schemas), (OP_CHANNEL, self._channels),
                  (OP_STATISTICS, [statistics]), (OP_CHUNK_INDEX, self._chunk_indexes),
                  (OP_ATTACHMENT_INDEX, []), (OP_METADATA_INDEX, [])]
        body: list[bytes] = []
        offsets: list[bytes] = []
        at = summary_start
        for opcode, records in groups:
            group = b''.join(records)
            body.append(group)
            offsets.append(_record(OP_SUMMARY_OFFSET, struct.pack('<BQQ', opcode, at,
                                                                  len(group))))
            at += len(group)
        summary_offset_start = at
        summary = b''.join(body + offsets)
        footer_head = struct.pack('<BQQQ', OP_FOOTER, 20, summary_start if summary else 0,
                                  summary_offset_start)
        crc = zlib.crc32(footer_head, zlib.crc32(summary))
        stream.write(summary + footer_head + _U32.pack(crc) + MAGIC)
