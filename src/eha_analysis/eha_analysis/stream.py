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

import struct
import warnings
from collections.abc import Callable, Iterable, Iterator
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from eha_analysis import bag as bagmod
from eha_analysis import mcap_records as mr
from eha_analysis.series import NotStreamable, Series
from eha_common import topics as node_io

Batch = dict[str, Series]                   # {topic: series} of the samples of one batch
Channels = dict[int, tuple[str, int]]       # channel id -> (topic, schema id)
Schemas = dict[int, str]                    # schema id -> message type
Located = dict[int, npt.NDArray[np.int64]]  # channel id -> (n, 3) [start, length, log time]
Decoder = Callable[[bytes], Any]            # raw CDR bytes -> message
Chunk = tuple[Any, Located, Any]            # (records, located, mcap_records.Bytes or None)

BATCH = 20000                   # messages per batch with the rosbags / mcap readers
GROUP = 8 * 1024 * 1024         # bytes of chunks decoded together by the own reader


class BagStream:
    """Iterate a bag's sampled topics chunk by chunk (see the module docstring).

    ``batches()`` yields {topic: {'t': array, field: array}} (only topics with samples in
    that batch), in file order; afterwards ``counts`` (messages per topic), ``diagnostics``
    (last values per status name) and ``warnings`` are set and ``finish()`` has checked the
    counts against metadata.yaml. ``expected(topic)``: whether the topic will have samples
    as far as known before reading (metadata.yaml counts of a finalized bag, else the
    channels), for consumers that must decide before reading.
    """

    def __init__(self, path: str | Path, reader: str = 'stream',
                 check_counts: bool = True) -> None:
        self.bag = bagmod.open_bag(path)
        self.path: Path = self.bag.path
        self.reader = reader
        self.check_counts = check_counts
        self.counts: dict[str, int] = {}
        self.diagnostics: dict[str, dict[str, Any]] = {}
        self.warnings: list[str] = list(self.bag.warnings)
        self.missing: list[str] = []
        self._seen: set[str] = set()
        self.meta_counts: dict[str, int] | None = self.bag.metadata_counts()

    # -- what is known before reading
    def expected(self, topic: str) -> bool | None:
        if self.meta_counts is not None and self.bag.finalized:
            return self.meta_counts.get(topic, 0) > 0
        return None                             # unknown until read

    # -- reading
    def batches(self) -> Iterator[Batch]:
        sampled = set(node_io.SAMPLED_TOPICS)
        source = self._own() if self.reader == 'stream' else self._through_reader()
        for batch in source:
            if batch:
                self._seen.update(batch)
                yield batch
        self._finish(sampled)

    def _finish(self, sampled: set[str]) -> None:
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

    def _generic(self, topic: str, raw: bytes, decode: Decoder,
                 rows: list[tuple[float, ...]]) -> None:
        n = self.counts.get(topic, 0)
        if topic == node_io.DIAGNOSTICS:
            got = mr.diagnostic_statuses(raw)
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
    def _columns(topic: str, rows: list[tuple[float, ...]]) -> Series:
        arr = np.asarray(rows, dtype=float)
        cols = ('t',) + node_io.FIELDS[topic]
        return {name: arr[:, i].copy() for i, name in enumerate(cols)}

    def _through_reader(self) -> Iterator[Batch]:
        """Batches from rosbags' / mcap's reader (their own message order and decoders)."""
        rows: dict[str, list[tuple[float, ...]]] = {}
        pending = 0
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
    def raw(self, topics: Iterable[str] | None = None) -> Iterator[tuple[str, str, int, bytes]]:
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

    def _own(self, located: bool = False) -> Iterator[Any]:
        """Batches, or (``located``) (records, located, channels, schemas) of each chunk."""
        bag = self.bag
        group_size = 1 if located else GROUP
        store = None                    # rosbags' typestore: made when first needed
        channels: Channels = {}         # id -> (topic, msgtype)
        schemas: Schemas = {}           # id -> name
        layouts = {t: mr.chunk_layout(t) for t in node_io.FIELDS}
        decoders: dict[str, Decoder] = {}
        last_end = -1
        last_log: dict[int, int] = {}
        try:
            f = open(bag.mcap, 'rb')  # noqa: SIM115 - closed below
        except OSError as exc:
            raise bagmod.BagError(f'{bag.mcap}: unreadable ({exc.strerror or exc})') from None
        try:
            f.seek(0, 2)
            size = bag.end if bag.end is not None else f.tell()
            pos = len(bagmod.MCAP_MAGIC)
            f.seek(pos)
            pending: tuple[Any, dict[int, bytes]] | None = None  # (records, {channel: index})
            group: list[Chunk] = []     # located chunks decoded together (numpy per call)
            group_bytes = 0
            while True:
                op = None
                if pos + 9 <= size:
                    head = f.read(9)
                    op, length = mr.REC.unpack(head)
                    if pos + 9 + length > size:
                        op = None
                if op == mr.OP_MESSAGE_INDEX:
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
                if op == mr.OP_SCHEMA or op == mr.OP_CHANNEL:
                    mr.meta_record(op, body, 0, len(body), schemas, channels)
                elif op == mr.OP_MESSAGE:
                    raise NotStreamable('a message outside the chunks')
                elif op == mr.OP_CHUNK:
                    start, end, _usize, _crc = struct.unpack_from('<QQQI', body, 0)
                    (clen,) = struct.unpack_from('<I', body, 28)
                    compression = body[32:32 + clen].decode()
                    off = 32 + clen
                    (rlen,) = struct.unpack_from('<Q', body, off)
                    records: Any = memoryview(body)[off + 8:off + 8 + rlen]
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
    def _decompress(compression: str, data: Any) -> bytes:
        if compression == 'zstd':
            try:
                import zstandard  # local: optional (without it: NotStreamable, rosbags reads)
            except ImportError:
                raise NotStreamable('zstd chunk without the zstandard module') from None
            return zstandard.ZstdDecompressor().decompressobj().decompress(data)
        raise NotStreamable(f'chunk compression {compression!r}')

    def _decode_group(self, group: list[Chunk], schemas: Schemas, channels: Channels,
                      layouts: dict[str, Any], decoders: dict[str, Decoder], store: Any,
                      last_log: dict[int, int]) -> Batch:
        """Decode located chunks [(records, per, words or None)] together -> one batch."""
        if len(group) == 1:
            records, per, words = group[0]
            if words is None:
                words = mr.Bytes(records)
        else:
            words = mr.Bytes(b''.join([r for r, _p, _w in group]))
            records = None
            shift = 0
            parts: dict[int, list[npt.NDArray[np.int64]]] = {}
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

    def _locate(self, records: Any, index: dict[int, bytes], schemas: Schemas,
                channels: Channels) -> tuple[Located, Any]:
        """({channel: (n, 3) [payload start, length, log time]} of one chunk's messages, in
        file order: from its message indexes, else by walking its records; its mcap_records.Bytes or
        None)."""
        got: tuple[Located, Any] | None = (mr.message_index(records, index, channels)
                                           if index else None)
        if got is not None:
            return got
        unpack = mr.REC.unpack_from
        msg = struct.Struct('<HIQ').unpack_from
        lists: dict[int, list[int]] = {}  # channel id -> [payload start, length, log time, ...]
        pos, n = 0, len(records)
        while pos + 9 <= n:
            op, length = unpack(records, pos)
            if op == mr.OP_MESSAGE:
                cid, _seq, log = msg(records, pos + 9)
                lst = lists.get(cid)
                if lst is None:
                    lst = lists[cid] = []
                lst += (pos + mr.MSG_HEAD, length - 22, log)
            elif op == mr.OP_SCHEMA or op == mr.OP_CHANNEL:
                mr.meta_record(op, records, pos + 9, pos + 9 + length, schemas, channels)
            pos += 9 + length
        per = {cid: np.asarray(lst, dtype=np.int64).reshape(-1, 3)
               for cid, lst in lists.items()}
        return per, None

    def _chunk(self, _records: Any, words: Any, per: Located, schemas: Schemas,
               channels: Channels, layouts: dict[str, Any], decoders: dict[str, Decoder],
               store: Any, last_log: dict[int, int]) -> Batch:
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
                    for k, (d_start, d_len, _log) in enumerate(info):
                        self.counts[topic] = count0 + k + 1
                        self._generic(topic, bytes(words.data[d_start:d_start + d_len]), dec,
                                      [])
                    self.counts[topic] = count0 + len(info)
                continue
            layout = layouts[topic]
            starts, lens = info[:, 0], info[:, 1]
            nf = len(node_io.FIELDS[topic])
            ok = np.zeros(len(info), bool)
            t = np.empty(len(info))
            vals = np.empty((len(info), nf))
            if layout is not None and (lens == layout[0]).all():
                okf, tf, vf = mr.decode_fixed(words, starts, layout)
                if okf.all():                       # every sample in the nodes' layout
                    cols = {'t': tf}
                    for j, name in enumerate(node_io.FIELDS[topic]):
                        cols[name] = vf[:, j].copy()
                    batch[topic] = cols
                    continue
            if layout is not None:
                fit = lens == layout[0]
                if fit.any():
                    okf, tf, vf = mr.decode_fixed(words, starts[fit], layout)
                    idx = np.nonzero(fit)[0][okf]
                    ok[idx] = True
                    t[idx] = tf[okf]
                    vals[idx] = vf[okf]
            if not ok.all():
                dec = self._decoder(decoders, store, schemas.get(sid, ''))
                for i in np.nonzero(~ok)[0]:
                    start, ln = int(starts[i]), int(lens[i])
                    self.counts[topic] = count0 + int(i) + 1
                    rows: list[tuple[float, ...]] = []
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
    def _decoder(decoders: dict[str, Decoder], store: Any, msgtype: str) -> Decoder:
        got = decoders.get(msgtype)
        if got is None:
            def dec(raw: bytes, msgtype: str = msgtype) -> Any:  # the typestore when needed
                return bagmod._rosbags_deserialize(store or bagmod.typestore(), msgtype, raw)
            decoders[msgtype] = got = dec
        return got
