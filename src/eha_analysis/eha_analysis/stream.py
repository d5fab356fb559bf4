"""A bag read chunk by chunk: per chunk, the decoded samples of every sampled topic as arrays.

:func:`eha_analysis.bag.load_bag` holds the whole run; this module never holds more than one
MCAP chunk (1 MB) and its decoded arrays, so what reads through it (the streaming scores of
:mod:`eha_analysis.scoring`, the figures' envelopes) needs memory independent of the run's
length.

:class:`BagStream` reads the MCAP file itself (the format's spec, https://mcap.dev/spec:
records ``opcode u8, length u64, body``; a chunk's records after its 40-byte head), which is
a third reader next to rosbags' and mcap's (``reader='stream'``). The nodes' own fixed
layout (:mod:`eha_common.cdr`: what every node publishes) is decoded for a whole chunk at
once with numpy; any other encoding of a message goes through rosbags' deserializer one
message at a time, like :func:`eha_analysis.bag.load_bag`. The values are the same floats,
in the same order per topic, as ``load_bag``'s (tested on every bag shape of the tests).
``reader='rosbags'`` / ``'mcap'`` stream through those readers instead, in batches of
``BATCH`` messages (slower; bounded memory as well).

Checks, as ``load_bag`` does them: message counts against metadata.yaml at the end,
malformed messages, empty and foreign bags, all as :class:`eha_analysis.bag.BagError`.

:class:`NotStreamable` is raised where this reader cannot promise ``load_bag``'s order (a
file whose chunks or messages are not in log-time order, a compressed chunk it cannot
open): the caller then falls back to the in-memory path.
"""

from __future__ import annotations

import re
import struct
import warnings

import numpy as np

from eha_analysis import bag as bagmod
from eha_common import topics as node_io

BATCH = 20000                   # messages per batch with the rosbags / mcap readers
GROUP = 8 * 1024 * 1024         # bytes of chunks decoded together by the own reader
_REC = struct.Struct('<BQ')
_OP_SCHEMA, _OP_CHANNEL, _OP_MESSAGE, _OP_CHUNK, _OP_MESSAGE_INDEX = 0x03, 0x04, 0x05, 0x06, 0x07
_MSG_HEAD = 31                  # opcode, length, channel, sequence, log time, publish time


class NotStreamable(Exception):
    """This bag cannot be streamed with ``load_bag``'s exact semantics (use ``load_bag``)."""


def _layout(topic):
    """(size, pad, (word columns, masks, expected words), value offsets [(offset, n)]) of
    the nodes' fixed layout of ``topic`` (eha_common.cdr.Encoder), or None. A message is
    read as the 8-byte words of its ``pad`` preceding bytes (pad + size a multiple of 8)
    and its own; the checks cover the encapsulation, the frame_id's length, the names and
    the counts: every byte but the stamp, the tag, the padding and the values."""
    enc = node_io._CODECS.get(topic)
    if enc is None:
        return None
    checks = [(0, b'\x00\x01'), (12, enc._head), (enc._rest_at, enc._rest)]
    values = []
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
    size = enc.size
    pad = -size % 8
    mask, expect = bytearray(pad + size), bytearray(pad + size)
    for o, b in checks:
        mask[pad + o:pad + o + len(b)] = b'\xff' * len(b)
        expect[pad + o:pad + o + len(b)] = b
    m = np.frombuffer(bytes(mask), '<u8')
    cols = np.nonzero(m)[0]
    return size, pad, (cols, m[cols].copy(), np.frombuffer(bytes(expect), '<u8')[cols].copy()), \
        [(pad + off, n) for off, n in values]


class _Bytes:
    """A bytes buffer whose runs of ``size`` bytes at many offsets are gathered by numpy in
    one call (a sliding-window view indexed by the offsets: one index per run, not per
    byte, nor a Python slice per run)."""

    def __init__(self, buf):
        self.data = buf
        self._u8 = np.frombuffer(buf, np.uint8)
        self._win = {}

    def rows(self, pos, size):
        """(n, size) uint8: buf[p:p + size] for each p of ``pos``; IndexError past the end."""
        win = self._win.get(size)
        if win is None:
            u8 = self._u8
            win = self._win[size] = np.lib.stride_tricks.as_strided(
                u8, shape=(max(u8.size - size + 1, 0), size), strides=(1, 1), writeable=False)
        return win[pos]

    def u64(self, pos):
        """The little-endian uint64 at each offset of ``pos``."""
        return self.rows(pos, 8).view('<u8')[:, 0]


def _decode_fixed(buf, starts, layout):
    """Vectorized decode of the messages at ``starts`` (payload offsets into the
    :class:`_Bytes` ``buf``) that have ``layout``: (ok mask, t [s], values [n, fields]), as
    eha_common.cdr.Encoder.decode reads them one by one."""
    size, pad, (cols, mask, expect), values = layout
    rows = buf.rows(starts - pad, pad + size)               # (n, pad + size), one copy
    ok = (((rows.view('<u8')[:, cols] ^ expect) & mask) == 0).all(axis=1)
    sec = rows[:, pad + 4:pad + 8].copy().view('<i4')[:, 0].astype(np.int64)
    nsec = rows[:, pad + 8:pad + 12].copy().view('<u4')[:, 0].astype(np.int64)
    t = (sec * 1_000_000_000 + nsec).astype(np.float64) / 1e9
    cols = [rows[:, off:off + 8 * n].copy().view('<f8') for off, n in values]
    return ok, t, np.concatenate(cols, axis=1) if len(cols) > 1 else cols[0]


_U32 = struct.Struct('<I')


def _cdr_string(raw, pos):
    """(text, end) of the CDR string at ``pos`` (aligned to 4 from the body's start)."""
    pos += -(pos - 4) % 4
    (n,) = _U32.unpack_from(raw, pos)
    pos += 4
    if n == 0 or pos + n > len(raw) or raw[pos + n - 1] != 0:
        raise ValueError('not a CDR string')
    return raw[pos:pos + n - 1].decode(), pos + n


def diagnostic_statuses(raw):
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
        out = []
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
            kvs = []
            for _ in range(nkv):
                key, pos = _cdr_string(raw, pos)
                value, pos = _cdr_string(raw, pos)
                kvs.append((key, value))
            out.append((name, kvs))
    except (struct.error, ValueError, IndexError):
        return None
    return out if len(raw) - pos <= 3 else None


class BagStream:
    """Iterate a bag's sampled topics chunk by chunk (see the module docstring).

    ``batches()`` yields {topic: {'t': array, field: array}} (only topics with samples in
    that batch), in file order; afterwards ``counts`` (messages per topic), ``diagnostics``
    (last values per status name) and ``warnings`` are set and ``finish()`` has checked the
    counts against metadata.yaml. ``expected(topic)``: whether the topic will have samples
    as far as known before reading (metadata.yaml counts of a finalized bag, else the
    channels), for consumers that must decide before reading.
    """

    def __init__(self, path, reader='stream', check_counts=True):
        self.bag = bagmod.open_bag(path)
        self.path = self.bag.path
        self.reader = reader
        self.check_counts = check_counts
        self.counts = {}
        self.diagnostics = {}
        self.warnings = list(self.bag.warnings)
        self.missing = []
        self._seen = set()
        self.meta_counts = self.bag.metadata_counts()

    # -- what is known before reading
    def expected(self, topic):
        if self.meta_counts is not None and self.bag.finalized:
            return self.meta_counts.get(topic, 0) > 0
        return None                             # unknown until read

    # -- reading
    def batches(self):
        sampled = set(node_io.SAMPLED_TOPICS)
        source = self._own() if self.reader == 'stream' else self._through_reader()
        for batch in source:
            if batch:
                self._seen.update(batch)
                yield batch
        self._finish(sampled)

    def _finish(self, sampled):
        bag = self.bag
        if self.check_counts and self.meta_counts is not None:
            for topic, n_meta in self.meta_counts.items():
                n = self.counts.get(topic, 0)
                if n < n_meta:
                    raise bagmod.BagError(f'{bag.mcap}: truncated ({topic}: metadata.yaml lists '
                                          f'{n_meta} messages, the file holds {n})')
                if n > n_meta and bag.finalized:
                    raise bagmod.BagError(f'{bag.mcap}: inconsistent ({topic}: metadata.yaml '
                                          f'lists {n_meta} messages, the file holds {n})')
        order = list(node_io.SAMPLED_TOPICS)
        if not self._seen & sampled:
            if not self.counts:
                raise bagmod.BagError(f'{bag.mcap}: empty bag (no messages)')
            raise bagmod.BagError(f'{bag.mcap}: foreign bag (none of the EHA sampled topics '
                                  f'{", ".join(order)})')
        self.missing = [t for t in order if t not in self._seen]
        if self.missing:
            self.warnings.append(f'{bag.path}: partial bag, missing topics: '
                                 f'{", ".join(self.missing)}')
        for text in self.warnings:
            warnings.warn(text, bagmod.BagWarning, stacklevel=3)

    def _generic(self, topic, raw, decode, rows):
        n = self.counts.get(topic, 0)
        if topic == node_io.DIAGNOSTICS:
            got = diagnostic_statuses(raw)
            if got is not None:
                for name, kvs in got:
                    self.diagnostics[name] = {k: bagmod._diag_value(v) for k, v in kvs}
                return
        try:
            msg = decode(raw)
            if topic == node_io.DIAGNOSTICS:
                for status in msg.status:
                    self.diagnostics[status.name] = {kv.key: bagmod._diag_value(kv.value)
                                                     for kv in status.values}
            else:
                rows.append(bagmod._sample_row(topic, msg))
        except Exception as exc:  # noqa: BLE001 - a malformed message makes the bag unusable
            raise bagmod.BagError(f'{self.bag.mcap}: malformed {topic} message #{n} '
                                  f'({bagmod._first_line(exc)})') from None

    @staticmethod
    def _columns(topic, rows):
        arr = np.asarray(rows, dtype=float)
        cols = ('t',) + node_io.FIELDS[topic]
        return {name: arr[:, i].copy() for i, name in enumerate(cols)}

    def _through_reader(self):
        """Batches from rosbags' / mcap's reader (their own message order and decoders)."""
        rows, pending = {}, 0
        for topic, _msgtype, _stamp, raw, decode in bagmod._iter_messages(self.bag,
                                                                          self.reader):
            self.counts[topic] = self.counts.get(topic, 0) + 1
            if topic in node_io.FIELDS:
                hit = node_io.fixed_layout(topic, raw)
                out = rows.setdefault(topic, [])
                if hit is not None:
                    out.append((hit[0] / 1e9, *hit[1]))
                else:
                    self._generic(topic, raw, decode, out)
                pending += 1
            elif topic == node_io.DIAGNOSTICS:
                self._generic(topic, raw, decode, [])
            if pending >= BATCH:
                yield {t: self._columns(t, r) for t, r in rows.items() if r}
                rows, pending = {}, 0
        yield {t: self._columns(t, r) for t, r in rows.items() if r}

    # -- the own reader
    def raw(self, topics=None):
        """Yield (topic, msgtype, log time [ns], raw CDR bytes) of every message, in file
        order (a recorded bag's log-time order), one chunk in memory; NotStreamable for a
        file whose chunks overlap in log time."""
        wanted = None if topics is None else set(topics)
        for records, per, channels, schemas in self._own(located=True):
            cids = [c for c in per if wanted is None or channels[c][0] in wanted]
            if not cids:
                continue
            info = np.concatenate([per[c] for c in cids])
            which = np.concatenate([np.full(len(per[c]), c) for c in cids])
            order = np.argsort(info[:, 0], kind='stable')
            for (start, length, log), cid in zip(info[order].tolist(), which[order].tolist(),
                                                 strict=True):
                topic, sid = channels[cid]
                yield topic, schemas.get(sid, ''), log, bytes(records[start:start + length])

    def _own(self, located=False):
        bag = self.bag
        group_size = 1 if located else GROUP
        store = None                    # rosbags' typestore: made when first needed
        channels = {}                   # id -> (topic, msgtype)
        schemas = {}                    # id -> name
        layouts = {t: _layout(t) for t in node_io.FIELDS}
        decoders = {}
        last_end = -1
        last_log = {}
        try:
            f = open(bag.mcap, 'rb')  # noqa: SIM115 - closed below
        except OSError as exc:
            raise bagmod.BagError(f'{bag.mcap}: unreadable ({exc.strerror or exc})') from None
        try:
            f.seek(0, 2)
            size = bag.end if bag.end is not None else f.tell()
            pos = len(bagmod.MCAP_MAGIC)
            f.seek(pos)
            pending = None              # (records, {channel: index bytes}) of a chunk
            group, group_bytes = [], 0  # located chunks decoded together (numpy per call)
            while True:
                op = None
                if pos + 9 <= size:
                    head = f.read(9)
                    op, length = _REC.unpack(head)
                    if pos + 9 + length > size:
                        op = None
                if op == _OP_MESSAGE_INDEX:
                    body = f.read(length)
                    pos += 9 + length
                    if pending is not None:
                        (cid,) = struct.unpack_from('<H', body, 0)
                        pending[1][cid] = body[2:]
                    continue
                if pending is not None:             # a chunk and all its indexes read
                    group.append((pending[0], *self._locate(pending[0], pending[1], schemas,
                                                            channels)))
                    group_bytes += len(pending[0])
                    pending = None
                if group and (group_bytes >= group_size or op is None or op == 0x0F
                              or op == 0x02):
                    if located:
                        yield from ((r, p, channels, schemas) for r, p, _w in group)
                    else:
                        yield self._decode_group(group, schemas, channels, layouts,
                                                 decoders, store, last_log)
                    group, group_bytes = [], 0
                if op is None:
                    break
                body = f.read(length)
                pos += 9 + length
                if op == _OP_SCHEMA or op == _OP_CHANNEL:
                    self._meta(op, body, 0, len(body), schemas, channels)
                elif op == _OP_MESSAGE:
                    raise NotStreamable('a message outside the chunks')
                elif op == _OP_CHUNK:
                    start, end, _usize, _crc = struct.unpack_from('<QQQI', body, 0)
                    (clen,) = struct.unpack_from('<I', body, 28)
                    compression = body[32:32 + clen].decode()
                    off = 32 + clen
                    (rlen,) = struct.unpack_from('<Q', body, off)
                    records = memoryview(body)[off + 8:off + 8 + rlen]
                    if compression:
                        records = self._decompress(compression, records)
                    if start < last_end:
                        raise NotStreamable('chunks overlap in log time')
                    last_end = end
                    pending = (records, {})
                elif op == 0x0F or op == 0x02:          # DataEnd, Footer: the data ends
                    break
        except (struct.error, UnicodeDecodeError, ValueError, IndexError) as exc:
            raise bagmod.BagError(f'{bag.mcap}: unreadable ({bagmod._first_line(exc)})') \
                from None
        finally:
            f.close()

    @staticmethod
    def _decompress(compression, data):
        if compression == 'zstd':
            try:
                import zstandard
            except ImportError:
                raise NotStreamable('zstd chunk without the zstandard module') from None
            return zstandard.ZstdDecompressor().decompressobj().decompress(data)
        raise NotStreamable(f'chunk compression {compression!r}')

    @staticmethod
    def _meta(op, buf, pos, end, schemas, channels):
        if op == _OP_SCHEMA:
            sid, n = struct.unpack_from('<HI', buf, pos)
            schemas[sid] = bytes(buf[pos + 6:pos + 6 + n]).decode()
        else:
            cid, sid, n = struct.unpack_from('<HHI', buf, pos)
            topic = bytes(buf[pos + 8:pos + 8 + n]).decode()
            channels[cid] = (topic, sid)

    @staticmethod
    def _indexed(records, index, channels):
        """{channel: (n, 3) [payload start, length, log time]} from the chunk's message
        indexes (file order), or None when they do not cover every record of the chunk
        (a chunk whose indexes a crash cut off, or one that also holds channel records)."""
        buf = np.frombuffer(records, np.uint8)
        cids, parts = [], []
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
        if offs.size and (buf[offs] != _OP_MESSAGE).any():
            return None
        words = _Bytes(records)
        head = words.rows(offs + 1, 22)             # record length u64, ..., log time u64
        lens = head[:, :8].copy().view('<u8')[:, 0].astype(np.int64)
        if int((lens + 9).sum()) != len(records):
            return None
        logs = head[:, 14:22].copy().view('<u8')[:, 0].astype(np.int64)
        info = np.stack((offs + _MSG_HEAD, lens - 22, logs), axis=1)
        ends = np.cumsum([p.size for p in parts])
        per = dict(zip(cids, np.split(info, ends[:-1]), strict=True))
        return per, words

    def _decode_group(self, group, schemas, channels, layouts, decoders, store, last_log):
        """Decode located chunks [(records, per, words or None)] together -> one batch."""
        if len(group) == 1:
            records, per, words = group[0]
            if words is None:
                words = _Bytes(records)
        else:
            words = _Bytes(b''.join([r for r, _p, _w in group]))
            records = None
            per, shift = {}, 0
            parts = {}
            for r, p, _w in group:
                for cid, info in p.items():
                    if shift:
                        info = info.copy()
                        info[:, 0] += shift
                    parts.setdefault(cid, []).append(info)
                shift += len(r)
            per = {cid: np.concatenate(v) if len(v) > 1 else v[0] for cid, v in parts.items()}
        return self._chunk(records, words, per, schemas, channels, layouts, decoders, store,
                           last_log)

    def _locate(self, records, index, schemas, channels):
        """({channel: (n, 3) [payload start, length, log time]} of one chunk's messages, in
        file order: from its message indexes, else by walking its records; its _Bytes or
        None)."""
        got = self._indexed(records, index, channels) if index else None
        if got is not None:
            return got
        unpack = _REC.unpack_from
        msg = struct.Struct('<HIQ').unpack_from
        lists = {}                  # channel id -> [payload start, length, log time, ...]
        pos, n = 0, len(records)
        while pos + 9 <= n:
            op, length = unpack(records, pos)
            if op == _OP_MESSAGE:
                cid, _seq, log = msg(records, pos + 9)
                lst = lists.get(cid)
                if lst is None:
                    lst = lists[cid] = []
                lst += (pos + _MSG_HEAD, length - 22, log)
            elif op == _OP_SCHEMA or op == _OP_CHANNEL:
                self._meta(op, records, pos + 9, pos + 9 + length, schemas, channels)
            pos += 9 + length
        per = {cid: np.asarray(lst, dtype=np.int64).reshape(-1, 3)
               for cid, lst in lists.items()}
        return per, None

    def _chunk(self, _records, words, per, schemas, channels, layouts, decoders, store,
               last_log):
        """Decode located messages -> batch."""
        # topics in the order of their first message, as the in-memory reader meets them
        order = sorted(per, key=lambda c: per[c][0, 0])
        batch = {}
        for cid in order:
            info = per[cid]
            if cid not in channels:
                raise bagmod.BagError(f'{self.bag.mcap}: unreadable (message on unknown '
                                      f'channel {cid})')
            topic, sid = channels[cid]
            logs = info[:, 2]
            prev = last_log.get(cid, -1)
            if logs[0] < prev or (logs.size > 1 and (np.diff(logs) < 0).any()):
                raise NotStreamable(f'{topic}: messages not in log-time order')
            last_log[cid] = int(logs[-1])
            count0 = self.counts.get(topic, 0)
            self.counts[topic] = count0 + len(info)
            if topic not in node_io.FIELDS:
                if topic == node_io.DIAGNOSTICS:
                    dec = self._decoder(decoders, store, schemas.get(sid, ''))
                    for i, (start, ln, _log) in enumerate(info):
                        self.counts[topic] = count0 + i + 1
                        self._generic(topic, bytes(words.data[start:start + ln]), dec, [])
                    self.counts[topic] = count0 + len(info)
                continue
            layout = layouts[topic]
            starts, lens = info[:, 0], info[:, 1]
            nf = len(node_io.FIELDS[topic])
            ok = np.zeros(len(info), bool)
            t = np.empty(len(info))
            vals = np.empty((len(info), nf))
            if layout is not None and (lens == layout[0]).all():
                okf, tf, vf = _decode_fixed(words, starts, layout)
                if okf.all():                       # every sample in the nodes' layout
                    cols = {'t': tf}
                    for j, name in enumerate(node_io.FIELDS[topic]):
                        cols[name] = vf[:, j].copy()
                    batch[topic] = cols
                    continue
            if layout is not None:
                fit = lens == layout[0]
                if fit.any():
                    okf, tf, vf = _decode_fixed(words, starts[fit], layout)
                    idx = np.nonzero(fit)[0][okf]
                    ok[idx] = True
                    t[idx] = tf[okf]
                    vals[idx] = vf[okf]
            if not ok.all():
                dec = self._decoder(decoders, store, schemas.get(sid, ''))
                for i in np.nonzero(~ok)[0]:
                    start, ln = int(starts[i]), int(lens[i])
                    self.counts[topic] = count0 + int(i) + 1
                    rows = []
                    self._generic(topic, bytes(words.data[start:start + ln]), dec, rows)
                    t[i] = rows[0][0]
                    vals[i] = rows[0][1:]
                self.counts[topic] = count0 + len(info)
            cols = {'t': t}
            for j, name in enumerate(node_io.FIELDS[topic]):
                cols[name] = vals[:, j].copy()
            batch[topic] = cols
        return batch

    @staticmethod
    def _decoder(decoders, store, msgtype):
        dec = decoders.get(msgtype)
        if dec is None:
            def dec(raw, msgtype=msgtype):      # the typestore only when a message needs it
                return bagmod._rosbags_deserialize(store or bagmod._typestore(), msgtype, raw)
            decoders[msgtype] = dec
        return dec


def stamps_ns(t):
    """header.stamp [ns] of t [s], as eha_analysis.scoring.join matches them."""
    return np.round(np.asarray(t) * 1e9).astype(np.int64)


class StreamJoin:
    """:func:`eha_analysis.scoring.join` of n series that arrive in pieces: the samples whose
    stamp every series has, in stamp order, each series' columns at them.

    Every series' stamps must increase strictly (as a recorded run's do); otherwise
    :class:`NotStreamable`. Held: per series, the samples that may still find their partners
    (those past the last stamp another series has shown); at most ``limit`` of them, else
    :class:`NotStreamable` (one series lagging by more than that)."""

    def __init__(self, n, limit=400_000):
        self.n = n
        self.limit = limit
        self._keys = [np.empty(0, np.int64) for _ in range(n)]
        self._cols = [None] * n
        self._last = [None] * n

    def add(self, i, t, cols):
        """Series i's next samples: stamps t [s], cols {name: array}."""
        keys = stamps_ns(t)
        if keys.size == 0:
            return
        if (keys.size > 1 and (np.diff(keys) <= 0).any()) or \
                (self._last[i] is not None and keys[0] <= self._last[i]):
            raise NotStreamable('stamps not strictly increasing')
        self._last[i] = int(keys[-1])
        if self._cols[i] is None or self._keys[i].size == 0:
            self._keys[i], self._cols[i] = keys, dict(cols)
        else:
            self._keys[i] = np.concatenate((self._keys[i], keys))
            self._cols[i] = {k: np.concatenate((self._cols[i][k], v)) for k, v in cols.items()}
        if self._keys[i].size > self.limit:
            raise NotStreamable('a series lags the others too far')

    def pop(self):
        """(stamps [ns], [cols of series i at them]) matched so far (may be empty)."""
        if any(c is None for c in self._cols):
            return np.empty(0, np.int64), None
        fast = self._prefix()
        if fast is not None:
            return fast
        common = self._keys[0]
        for k in self._keys[1:]:
            common = np.intersect1d(common, k, assume_unique=True)
        out = []
        for i in range(self.n):
            keys = self._keys[i]
            hit = np.isin(keys, common, assume_unique=True)
            out.append({k: v[hit] for k, v in self._cols[i].items()})
            # keep what may still match: past every other series' last stamp, or held by
            # every other series that has already passed it
            keep = ~hit
            for j in range(self.n):
                if j != i:
                    keep &= (keys > self._last[j]) | np.isin(keys, self._keys[j],
                                                             assume_unique=True)
            self._keys[i] = keys[keep]
            self._cols[i] = {k: v[keep] for k, v in self._cols[i].items()}
        return common, out


    def _prefix(self):
        """pop() where the series held agree on their first m stamps (m: the shortest) and
        at most one holds more (the case of a recorded run: every topic stamped alike):
        the same result without the set operations; None otherwise."""
        keys = self._keys
        m = min(k.size for k in keys)
        longer = [i for i, k in enumerate(keys) if k.size > m]
        if len(longer) > 1:
            return None
        k0 = keys[longer[0] if longer else 0][:m]
        if any(not np.array_equal(k[:m], k0) for k in keys):
            return None
        out = [{c: v[:m] for c, v in cols.items()} for cols in self._cols]
        for i in range(self.n):
            if i in longer:
                rest = keys[i][m:]
                keep = np.ones(rest.size, bool)
                for j in range(self.n):
                    if j != i:     # as pop: past every other series' last stamp (none holds it)
                        keep &= rest > self._last[j]
                self._keys[i] = rest[keep]
                self._cols[i] = {c: v[m:][keep] for c, v in self._cols[i].items()}
            else:
                self._keys[i] = keys[i][:0]
                self._cols[i] = {c: v[:0] for c, v in self._cols[i].items()}
        return k0, out


class Envelope:
    """:func:`eha_analysis.plots.envelope` of a series arriving in pieces, in fixed memory.

    Up to ``4 * pairs`` samples: every sample (the figure is today's). Beyond: the minimum
    and maximum of each bucket of b consecutive samples (b doubles, merging neighbours,
    whenever there would be more than 2 * pairs buckets), and the first and last sample."""

    def __init__(self, pairs=1000):
        self.pairs = pairs
        self._t, self._y = [], []          # raw pieces while short
        self._raw = 0
        self.b = None                      # samples per bucket once long
        self._bk = None                    # (tmin, ymin, tmax, ymax) arrays
        self._carry = (np.empty(0), np.empty(0))
        self.first = self.last = None
        self.nonzero = False

    def add(self, t, y):
        t, y = np.asarray(t, float), np.asarray(y, float)
        if y.size == 0:
            return
        self.nonzero = self.nonzero or bool(np.any(y != 0))
        if self.first is None:
            self.first = (t[0], y[0])
        self.last = (t[-1], y[-1])
        if self.b is None:
            self._t.append(t)
            self._y.append(y)
            self._raw += y.size
            if self._raw <= 4 * self.pairs:
                return
            t, y = np.concatenate(self._t), np.concatenate(self._y)
            self._t = self._y = None
            self.b = 1
            self._bk = (np.empty(0),) * 4
        ct, cy = self._carry
        t, y = np.concatenate((ct, t)), np.concatenate((cy, y))
        full = (y.size // self.b) * self.b
        if full:
            tt, yy = t[:full].reshape(-1, self.b), y[:full].reshape(-1, self.b)
            rows = np.arange(tt.shape[0])
            lo, hi = np.argmin(yy, axis=1), np.argmax(yy, axis=1)
            new = (tt[rows, lo], yy[rows, lo], tt[rows, hi], yy[rows, hi])
            self._bk = tuple(np.concatenate((a, b)) for a, b in zip(self._bk, new,
                                                                      strict=True))
        self._carry = (t[full:], y[full:])
        while self._bk[0].size > 2 * self.pairs:
            self._merge()

    def _merge(self):
        m = (self._bk[0].size // 2) * 2
        tmin, ymin, tmax, ymax = (a[:m].reshape(-1, 2) for a in self._bk)
        rest = tuple(a[m:] for a in self._bk)
        lo = np.where(ymin[:, 1] < ymin[:, 0], 1, 0)
        hi = np.where(ymax[:, 1] > ymax[:, 0], 1, 0)
        r = np.arange(tmin.shape[0])
        merged = (tmin[r, lo], ymin[r, lo], tmax[r, hi], ymax[r, hi])
        self.b *= 2
        # an odd last bucket goes back to the carry's front: its samples are gone, so keep
        # it as its two extremes (at most two samples, still within one bucket)
        if rest[0].size:
            ct, cy = self._carry
            pts = sorted({(rest[0][0], rest[1][0]), (rest[2][0], rest[3][0])})
            self._carry = (np.concatenate(([p[0] for p in pts], ct)),
                           np.concatenate(([p[1] for p in pts], cy)))
        self._bk = merged

    def curve(self):
        """(t, y) to draw."""
        if self.b is None:
            if not self._t:
                return np.empty(0), np.empty(0)
            return np.concatenate(self._t), np.concatenate(self._y)
        tmin, ymin, tmax, ymax = self._bk
        ct, cy = self._carry
        t = np.concatenate((tmin, tmax, ct, [self.first[0], self.last[0]]))
        y = np.concatenate((ymin, ymax, cy, [self.first[1], self.last[1]]))
        order = np.argsort(t, kind='stable')
        t, y = t[order], y[order]
        keep = np.ones(t.size, bool)
        keep[1:] = (t[1:] != t[:-1]) | (y[1:] != y[:-1])
        return t[keep], y[keep]


class TruthErrors:
    """The error of the true position, e = z_true - z_d [m], on a bag's truth samples that
    have a reference, in stamp order and in pieces: iterate for (t, e) arrays; afterwards
    ``has`` says whether the bag had both topics. The streamed form of what
    ``eha score --twin`` pairs (eha_bringup.commands.score._error); NotStreamable where the
    stamps do not increase."""

    def __init__(self, path, reader='stream'):
        self.path = path
        self.reader = reader
        self.has = None

    def __iter__(self):
        T, R = node_io.TRUTH, node_io.REFERENCE
        bs = BagStream(self.path, self.reader)
        j = StreamJoin(2)
        with warnings.catch_warnings():
            warnings.simplefilter('ignore', bagmod.BagWarning)
            for batch in bs.batches():
                if T in batch:
                    j.add(0, batch[T]['t'], {'t': batch[T]['t'], 'z': batch[T]['z_true']})
                if R in batch:
                    j.add(1, batch[R]['t'], {'z_d': batch[R]['z_d']})
                _k, got = j.pop()
                if got is not None and got[0]['t'].size:
                    yield got[0]['t'], got[0]['z'] - got[1]['z_d']
        self.has = bs.counts.get(T, 0) > 0 and bs.counts.get(R, 0) > 0
