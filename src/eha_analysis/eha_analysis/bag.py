"""Rosbag2 (MCAP storage) bags of an EHA run: crash-tolerant reading, decoding, loss
accounting. Writing (the recorder's :class:`eha_analysis.bag_writer.BagWriter`, rosbag2's
``metadata.yaml``, :func:`eha_analysis.bag_writer.repair`) is :mod:`eha_analysis.bag_writer`.

Only public APIs and documented formats are used, so an upgrade of rosbags / mcap /
mcap-ros2-support either keeps working or fails ``test/recording/test_bag_formats.py``:

- the MCAP file is written by :class:`eha_analysis.mcap_writer.McapWriter`, which writes the
  same bytes as the ``mcap`` package's own ``mcap.writer.Writer`` for the same calls (tested
  byte for byte) at a fraction of its cost per message;
- reading goes through ``rosbags.rosbag2.Reader`` + ``Typestore.deserialize_cdr`` or
  ``mcap.reader.make_reader`` + ``mcap_ros2.decoder.DecoderFactory``, two independent
  implementations. The nodes' hot path decodes with :mod:`eha_common.cdr`; nothing here does.

The payloads are the raw CDR bytes the subscriptions hand over; nothing is re-encoded.

Log time. A message's log (and publish) time is its *receive* time on the recorder's ROS clock
(system time, or /clock with ``use_sim_time``), made non-decreasing so the file is in log-time
order; scoring never uses it: it reads ``header.stamp`` = t_k from the payload.

Crash tolerance (SIGKILL, power loss of the process). Every ``flush_period`` seconds the
writer closes the pending chunk (``Writer.flush()``) and then replaces ``metadata.yaml``
atomically with the counts of what is on disk. So at any instant the directory holds a
metadata.yaml whose counts are <= what the file holds, and an MCAP file that is complete up
to its last chunk but has no summary and no footer. :func:`open_bag` detects the missing
footer, takes the longest prefix of whole records (MCAP spec: opcode, u64 length, body) and
appends an empty DataEnd and a footer without summary (spec records) in memory; both readers
read that image (rosbags from a temporary .mcap file, mcap from memory).
:func:`eha_analysis.bag_writer.repair` writes such a bag out as a finalized bag.

Disk full / I/O errors. An OSError on write, flush or close becomes one :class:`BagError`
(``disk full: ... (bag kept up to t = ...)``); the MCAP file is cut back to the end of the
last complete chunk, metadata.yaml is rewritten with exactly those counts (if the disk takes
it; otherwise the previous one, whose counts are <= the file's, stays), and ``close()`` does
not raise again.

Reading. :func:`load_bag` decodes the sampled topics into numpy arrays keyed by the
:mod:`eha_common.topics` layouts, with either reader, and checks the message counts against
metadata.yaml. :func:`message_counts` / :func:`missing_samples` account for losses from the
finalised bag. Every unusable input raises :class:`BagError` with a one-line message that
names the file. This module imports no ROS Python package.
"""

from __future__ import annotations

import functools
import io
import json
import os
import struct
import tempfile
import warnings
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import yaml
from eha_common.topics import (  # noqa: F401 - re-exported for the recorder and the readers
    CLOCK_TYPE,
    DIAGNOSTIC_ARRAY,
    FIELDS,
    JOINT_STATE,
    STATE_FIELDS,
    TOPIC_TYPES,
)

from eha_common import topics as node_io

MCAP_MAGIC = b'\x89MCAP0\r\n'
_OP_HEADER, _OP_FOOTER, _OP_CHUNK, _OP_DATA_END = 0x01, 0x02, 0x06, 0x0F
#: the run labels the recorder stores in metadata.yaml custom_data (scoring reads them)
RUN_KEYS = ('controller', 'trajectory', 'case', 'mode')


class BagError(Exception):
    """A bag that cannot be used or written (missing, empty, truncated, foreign, disk full);
    one line, names the file."""


class BagWarning(UserWarning):
    """A bag that is usable with limits (partial, not finalized)."""


def _first_line(exc):
    text = str(exc).strip()
    return f'{type(exc).__name__}: {text.splitlines()[0]}' if text else type(exc).__name__


@functools.lru_cache(maxsize=1)
def typestore():
    """rosbags' type store of the Jazzy messages (one, cached)."""
    from rosbags.typesys import Stores, get_typestore
    return get_typestore(Stores.ROS2_JAZZY)


# --------------------------------------------------------------------------- opening

@dataclass
class BagFile:
    """A located bag: its directory (or None), MCAP file, metadata and a readable image."""
    path: Path                      # what the user named
    mcap: Path
    directory: Path | None
    metadata: dict | None           # rosbag2_bagfile_information, or None
    finalized: bool                 # the MCAP file has its footer
    end: int | None = None          # not finalized: end of the last whole record [bytes]
    warnings: list = field(default_factory=list)

    @property
    def image(self):
        """The recovered file (read up to ``end``, then a DataEnd and a footer) when not
        finalized, else None; built on demand (it is the whole file in memory)."""
        if self.end is None:
            return None
        with open(self.mcap, 'rb') as f:
            return _recovered_image(f.read(self.end), self.end)

    def stream(self):
        return io.BytesIO(self.image) if self.end is not None else open(self.mcap, 'rb')

    def metadata_counts(self):
        if not self.metadata:
            return None
        return {t['topic_metadata']['name']: int(t['message_count'])
                for t in self.metadata.get('topics_with_message_count') or []}

    @property
    def custom_data(self):
        """metadata.yaml custom_data (what ran: controller, trajectory, case, ...), or {}."""
        data = (self.metadata or {}).get('custom_data')
        return {str(k): str(v) for k, v in data.items()} if isinstance(data, dict) else {}

    @property
    def params(self):
        """The scenario's params.yaml next to the bag (bringup writes it), or {}."""
        for cand in ([self.directory / 'params.yaml'] if self.directory else []) + \
                [self.mcap.parent / 'params.yaml']:
            if cand.is_file():
                try:
                    data = yaml.safe_load(cand.read_text())
                except yaml.YAMLError:
                    return {}
                return data if isinstance(data, dict) else {}
        return {}


def _scan_records(data):
    """(end of the last whole top-level record, saw footer, number of whole chunks) of the
    bytes ``data`` or of an open binary file (only the record headers are read)."""
    if isinstance(data, (bytes, bytearray, memoryview)):
        def head(pos):
            return data[pos:pos + 9]
        size = len(data)
    else:
        def head(pos):
            data.seek(pos)
            return data.read(9)
        data.seek(0, os.SEEK_END)
        size = data.tell()
    pos, chunks = len(MCAP_MAGIC), 0
    while pos + 9 <= size:
        rec = head(pos)
        op = rec[0]
        (length,) = struct.unpack_from('<Q', rec, 1)
        end = pos + 9 + length
        if end > size:
            break
        if op == _OP_FOOTER:
            return end, True, chunks
        if op == _OP_CHUNK:
            chunks += 1
        pos = end
    return pos, False, chunks


def _recovered_image(data, end):
    """The first ``end`` bytes plus an empty DataEnd, a summary-less footer and the magic."""
    tail = bytes([_OP_DATA_END]) + struct.pack('<QI', 4, 0)
    tail += bytes([_OP_FOOTER]) + struct.pack('<QQQI', 20, 0, 0, 0) + MCAP_MAGIC
    return data[:end] + tail


def open_bag(path):
    """Locate and check a bag directory or .mcap file; raises BagError naming the file."""
    path = Path(path)
    directory, metadata = None, None
    if not path.exists():
        raise BagError(f'{path}: no such bag')
    if path.is_dir():
        directory = path
        meta = path / 'metadata.yaml'
        mcaps = sorted(path.glob('*.mcap'))
        if meta.is_file():
            try:
                doc = yaml.safe_load(meta.read_text())
                metadata = doc['rosbag2_bagfile_information']
                files = [path / Path(f).name for f in metadata['relative_file_paths']]
                storage = metadata.get('storage_identifier')
            except (yaml.YAMLError, KeyError, TypeError, UnicodeDecodeError) as exc:
                raise BagError(f'{meta}: not a rosbag2 metadata file ({exc})') from None
            if storage != 'mcap':
                raise BagError(f'{path}: foreign bag (storage {storage!r}, expected mcap)')
            if len(files) != 1:
                raise BagError(f'{path}: expected one MCAP file, metadata lists {len(files)}')
            if not files[0].is_file():
                raise BagError(f'{files[0]}: missing (listed in {meta})')
            mcap = files[0]
        elif mcaps:
            mcap = mcaps[0]
        elif any(path.iterdir()):
            raise BagError(f'{path}: foreign bag (no metadata.yaml and no .mcap file)')
        else:
            raise BagError(f'{path}: empty bag directory')
    else:
        mcap = path
    # the header and the last bytes only: a long bag is not read into memory to be opened
    try:
        with open(mcap, 'rb') as f:
            f.seek(0, os.SEEK_END)
            size = f.tell()
            f.seek(0)
            data = f.read(4096)
            f.seek(max(0, size - len(MCAP_MAGIC)))
            tail = f.read()
    except OSError as exc:
        raise BagError(f'{mcap}: unreadable ({exc.strerror or exc})') from None
    if not data:
        raise BagError(f'{mcap}: empty file')
    if not data.startswith(MCAP_MAGIC):
        raise BagError(f'{mcap}: not an MCAP file')
    if len(data) < 9 + len(MCAP_MAGIC) or data[len(MCAP_MAGIC)] != _OP_HEADER:
        raise BagError(f'{mcap}: truncated (no MCAP header record)')
    hstart = len(MCAP_MAGIC) + 9
    if hstart + 4 > len(data):
        raise BagError(f'{mcap}: truncated (no MCAP header record)')
    (plen,) = struct.unpack_from('<I', data, hstart)
    profile = data[hstart + 4:hstart + 4 + plen].decode(errors='replace')
    if profile != 'ros2':
        raise BagError(f'{mcap}: foreign MCAP file (profile {profile!r}, expected ros2)')
    bag = BagFile(path=path, mcap=mcap, directory=directory, metadata=metadata, finalized=True)
    if tail != MCAP_MAGIC or size < 2 * len(MCAP_MAGIC) + 29:
        try:
            with open(mcap, 'rb') as f:
                end, footer, chunks = _scan_records(f)
        except OSError as exc:
            raise BagError(f'{mcap}: unreadable ({exc.strerror or exc})') from None
        if footer:
            raise BagError(f'{mcap}: corrupt (data after the MCAP footer)')
        bag.finalized = False
        bag.end = end
        bag.warnings.append(
            f'{mcap}: recording was not finalized (no MCAP footer): read up to the last whole '
            f'chunk ({chunks} chunks, {size - end} trailing bytes dropped)')
    if directory is not None and metadata is None:
        bag.warnings.append(f'{directory}: no metadata.yaml, reading {mcap.name} alone')
    return bag


def _as_bag(bag):
    return open_bag(bag) if isinstance(bag, (str, Path)) else bag


# --------------------------------------------------------------------------- raw reading

def _rosbags_deserialize(store, msgtype, raw):
    """rosbags' public ``Typestore.deserialize_cdr``, tolerating Fast-CDR's trailing padding.

    deserialize_cdr rejects more than 3 unread bytes, but Fast-CDR (rclpy's serializer) aligns
    an empty float64 sequence (JointState.velocity/effort of a named vector) to 8 bytes and
    leaves up to 8 padding bytes after the last field. A message that decodes with its last
    4 or 8 bytes removed had exactly those bytes as padding (a real field would be missing).
    """
    try:
        return store.deserialize_cdr(raw, msgtype)
    except Exception as first:  # noqa: BLE001 - any failure: retry without padding
        for cut in (4, 8):
            if len(raw) - cut >= 8:
                try:
                    return store.deserialize_cdr(raw[:len(raw) - cut], msgtype)
                except Exception:  # noqa: BLE001, S112
                    continue
        raise first from None


def _iter_messages(bag, reader='rosbags', topics=None):
    """Yield (topic, msgtype, log_time_ns, raw CDR, decode) in log-time order.

    ``decode(raw)`` is the reader's own deserializer (rosbags typestore / mcap_ros2).
    """
    bag = _as_bag(bag)
    wanted = None if topics is None else set(topics)
    try:
        if reader == 'rosbags':
            from rosbags.rosbag2 import Reader
            store = typestore()
            with tempfile.TemporaryDirectory(prefix='eha_bag_') as tmp:
                if bag.finalized:
                    target = bag.directory if bag.metadata is not None else bag.mcap
                else:
                    target = Path(tmp) / bag.mcap.name
                    target.write_bytes(bag.image)
                with Reader(target) as rb:
                    conns = [c for c in rb.connections if wanted is None or c.topic in wanted]
                    decoders = {}
                    if conns:
                        for conn, stamp, data in rb.messages(connections=conns):
                            dec = decoders.get(conn.msgtype)
                            if dec is None:
                                dec = decoders[conn.msgtype] = functools.partial(
                                    _rosbags_deserialize, store, conn.msgtype)
                            yield conn.topic, conn.msgtype, stamp, data, dec
        elif reader == 'mcap':
            from mcap.reader import make_reader
            from mcap_ros2.decoder import DecoderFactory
            factory = DecoderFactory()
            decoders = {}
            with bag.stream() as stream:
                mr = make_reader(stream)
                for schema, channel, message in mr.iter_messages(
                        topics=None if wanted is None else sorted(wanted)):
                    dec = decoders.get(channel.schema_id)
                    if dec is None:
                        dec = decoders[channel.schema_id] = factory.decoder_for(
                            channel.message_encoding, schema)
                    yield (channel.topic, schema.name if schema else '', message.log_time,
                           message.data, dec)
        else:
            raise ValueError(f'unknown reader {reader!r}')
    except (BagError, ValueError) as exc:
        if isinstance(exc, BagError) or 'unknown reader' in str(exc):
            raise
        raise BagError(f'{bag.mcap}: unreadable ({_first_line(exc)})') from None
    except Exception as exc:  # noqa: BLE001 - any reader failure is an unusable bag
        raise BagError(f'{bag.mcap}: unreadable ({_first_line(exc)})') from None


def iter_raw(bag, topics=None, reader='rosbags'):
    """Yield (topic, msgtype, log_time_ns, raw CDR bytes) in log-time order."""
    for topic, msgtype, stamp, data, _dec in _iter_messages(bag, reader, topics):
        yield topic, msgtype, stamp, data


def count_messages(bag, reader='rosbags'):
    """Messages per topic actually in the file (topics with at least one message)."""
    counts = {}
    for topic, _msgtype, _t, _data in iter_raw(bag, reader=reader):
        counts[topic] = counts.get(topic, 0) + 1
    return counts


def message_counts(path):
    """{topic: messages} of a bag as it is on disk (every recorded topic, maybe 0).

    A finalised bag: metadata.yaml's counts (written at close); without metadata.yaml, or
    when the recording was not finalised (metadata.yaml then lags the file), the messages in
    the MCAP file counted (up to its last whole chunk).
    """
    bag = _as_bag(path)
    meta = bag.metadata_counts()
    if bag.finalized and meta is not None:
        return meta
    counted = count_messages(bag, reader='mcap')
    return {**{t: 0 for t in (meta or {})}, **counted}


def missing_samples(path, steps):
    """{sampled topic: samples missing of ``steps``} (0 for a complete recording)."""
    counts = message_counts(path)
    return {t: max(0, int(steps) - counts.get(t, 0)) for t in node_io.SAMPLED_TOPICS}


#: custom_data key of the samples the nodes published, JSON {topic: count} (the recorder that
#: merges spools writes it: eha_common.spool's END records)
PUBLISHED_KEY = 'published'


def lost_samples(path):
    """{sampled topic: samples the nodes published that the bag lacks}, or None when the bag
    does not say what was published (it was not recorded through spools)."""
    bag = _as_bag(path)
    try:
        published = json.loads(bag.custom_data.get(PUBLISHED_KEY, ''))
        published = {t: int(published.get(t, 0)) for t in node_io.SAMPLED_TOPICS}
    except (ValueError, TypeError, AttributeError):   # not a {topic: count} object
        return None
    counts = message_counts(bag)
    return {t: max(0, n - counts.get(t, 0)) for t, n in published.items()}


def missing_text(missing, steps):
    """What a recording lacks, in words, worst topic first: 'lacks 30000 of 30000 samples
    (all) on /eha/state, 1088 of 30000 on /eha/monitor/alarm' for ``missing`` as
    :func:`missing_samples` gives it; complete topics are not named ('' if none lacks any)."""
    parts = [f'{n} of {steps}{" samples" if not i else ""}{" (all)" if n >= steps else ""} '
             f'on {t}'
             for i, (t, n) in enumerate(sorted(((t, n) for t, n in missing.items() if n > 0),
                                               key=lambda tn: (-tn[1], tn[0])))]
    return 'lacks ' + ', '.join(parts) if parts else ''


# --------------------------------------------------------------------------- decoding

@dataclass
class BagData:
    """The decoded content of one bag."""
    path: Path
    series: dict            # topic -> {'t': array[s], field: array}
    counts: dict            # topic -> messages in the file
    metadata_counts: dict | None
    diagnostics: dict       # status name -> {key: value} of the last /diagnostics per status
    params: dict
    finalized: bool
    reader: str
    warnings: list
    missing: list           # sampled topics absent or empty
    custom_data: dict = field(default_factory=dict)   # metadata.yaml custom_data

    @property
    def label(self):
        return self.path.name.removesuffix('.mcap')


def _diag_value(text):
    try:
        number = float(text)
    except (TypeError, ValueError):
        return text
    return int(number) if number.is_integer() and 'e' not in text.lower() \
        and '.' not in text else number


def _sample_row(topic, msg):
    """(t, values...) of one decoded sample message; ValueError/AttributeError if malformed."""
    t = (msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec) / 1e9
    if topic == node_io.STATE:
        if len(msg.position) != 1 or len(msg.velocity) != 1 or len(msg.effort) != 1:
            raise ValueError(f'malformed {topic} message at t={t:.6f} s')
        return (t, float(msg.position[0]), float(msg.velocity[0]), float(msg.effort[0]))
    names = FIELDS[topic]
    if tuple(msg.name) != names or len(msg.position) != len(names):
        raise ValueError(f'{topic} message at t={t:.6f} s does not have the layout '
                         f'{list(names)}')
    return (t, *(float(x) for x in msg.position))


def load_bag(path, reader='rosbags', check_counts=True):
    """Decode a bag's sampled topics and last diagnostics; raises BagError, warns BagWarning."""
    bag = open_bag(path)
    sampled = list(node_io.SAMPLED_TOPICS)
    rows = {t: [] for t in sampled}
    diagnostics = {}
    counts = {}
    for topic, _msgtype, _stamp, raw, decode in _iter_messages(bag, reader):
        counts[topic] = counts.get(topic, 0) + 1
        if topic not in rows and topic != node_io.DIAGNOSTICS:
            continue
        if topic in rows:
            # the nodes' own fixed layout (a signed run): decoded directly, 15x cheaper than
            # a typestore; any other encoding goes through the reader's deserializer
            hit = node_io.fixed_layout(topic, raw)
            if hit is not None:
                rows[topic].append((hit[0] / 1e9, *hit[1]))
                continue
        try:
            msg = decode(raw)
            if topic == node_io.DIAGNOSTICS:
                for status in msg.status:
                    diagnostics[status.name] = {kv.key: _diag_value(kv.value)
                                                for kv in status.values}
            else:
                rows[topic].append(_sample_row(topic, msg))
        except Exception as exc:  # noqa: BLE001 - a malformed message makes the bag unusable
            raise BagError(f'{bag.mcap}: malformed {topic} message #{counts[topic]} '
                           f'({_first_line(exc)})') from None
    meta_counts = bag.metadata_counts()
    warns = list(bag.warnings)
    if check_counts and meta_counts is not None:
        for topic, n_meta in meta_counts.items():
            n = counts.get(topic, 0)
            if n < n_meta:
                raise BagError(f'{bag.mcap}: truncated ({topic}: metadata.yaml lists {n_meta} '
                               f'messages, the file holds {n})')
            if n > n_meta and bag.finalized:
                raise BagError(f'{bag.mcap}: inconsistent ({topic}: metadata.yaml lists '
                               f'{n_meta} messages, the file holds {n})')
    if not any(rows[t] for t in sampled):
        if not counts:
            raise BagError(f'{bag.mcap}: empty bag (no messages)')
        raise BagError(f'{bag.mcap}: foreign bag (none of the EHA sampled topics '
                       f'{", ".join(sampled)})')
    missing = [t for t in sampled if not rows[t]]
    if missing:
        warns.append(f'{bag.path}: partial bag, missing topics: {", ".join(missing)}')
    series = {}
    for topic in sampled:
        if not rows[topic]:
            continue
        arr = np.asarray(rows[topic], dtype=float)
        cols = ('t',) + FIELDS[topic]
        series[topic] = {name: arr[:, i].copy() for i, name in enumerate(cols)}
    for text in warns:
        warnings.warn(text, BagWarning, stacklevel=2)
    return BagData(path=bag.path, series=series, counts=counts, metadata_counts=meta_counts,
                   diagnostics=diagnostics, params=bag.params, finalized=bag.finalized,
                   reader=reader, warnings=warns, missing=missing, custom_data=bag.custom_data)
