"""Rosbag2 (MCAP storage) bags of an EHA run: writing, crash-tolerant reading, decoding.

Writing (:class:`BagWriter`, used by the recorder node) goes through rosbags' ``Writer`` with
the MCAP storage plugin, so a bag is a rosbag2 directory (``metadata.yaml`` + ``<name>.mcap``,
``ros2msg`` schemas, ``cdr`` encoding, rosbag2 metadata version 8 = Jazzy) that ``ros2 bag``,
Foxglove and PlotJuggler open. The payloads are the raw CDR bytes the subscriptions hand over;
nothing is re-encoded.

Log time. A message's log (and publish) time is its *receive* time on the recorder's ROS clock
(system time, or /clock with ``use_sim_time``), made non-decreasing so the file is in log-time
order; scoring never uses it: it reads ``header.stamp`` = t_k from the payload.

Crash tolerance (SIGKILL, power loss of the process). The writer closes the pending MCAP chunk
every ``flush_period`` seconds (and whenever it grows past 1 MiB), flushes the file, and then
rewrites ``metadata.yaml`` atomically with the counts of what is on disk. So at any instant the
directory holds a metadata.yaml whose counts are <= what the file holds, and an MCAP file that is
complete up to its last chunk but has no summary and no footer. :func:`open_bag` detects the
missing footer, takes the longest prefix of whole records, appends an empty DataEnd and a footer
without summary in memory, and hands that image to both readers (rosbags falls back to a
linear scan, mcap to its non-seeking reader). :func:`repair` writes such a bag out as a clean,
finalized bag for tools that insist on a footer.

Reading. :func:`load_bag` decodes the sampled topics into numpy arrays keyed by the
``eha_plant.node_io`` layouts, with either reader (``rosbags`` or ``mcap``, independent
implementations), and checks the message counts against metadata.yaml. Every unusable input
raises :class:`BagError` with a one-line message that names the file.
"""

from __future__ import annotations

import io
import os
import struct
import time
import warnings
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import yaml
from eha_common.topics import (  # noqa: F401 - re-exported for the bag readers
    CLOCK_TYPE,
    DIAGNOSTIC_ARRAY,
    FIELDS,
    JOINT_STATE,
    STATE_FIELDS,
    TOPIC_TYPES,
)

from eha_common import topics as node_io

MCAP_MAGIC = b'\x89MCAP0\r\n'
ROSBAG2_VERSION = 8  # Jazzy's rosbag2 writes and reads version 8
_OP_HEADER, _OP_FOOTER, _OP_DATA_END = 0x01, 0x02, 0x0F


class BagError(Exception):
    """A bag that cannot be used (missing, empty, truncated, foreign); one line, names the file."""


class BagWarning(UserWarning):
    """A bag that is usable with limits (partial, not finalized)."""


def _typestore():
    from rosbags.typesys import Stores, get_typestore
    return get_typestore(Stores.ROS2_JAZZY)


def _rosbags_qos(profile):
    """rosbags Qos of an rclpy QoSProfile (what the recorded topic was offered/recorded with)."""
    from rosbags.interfaces import (
        Qos,
        QosDurability,
        QosHistory,
        QosLiveliness,
        QosReliability,
        QosTime,
    )

    def dur(d):
        ns = d.nanoseconds if hasattr(d, 'nanoseconds') else 0
        return QosTime(ns // 1_000_000_000, ns % 1_000_000_000)
    return Qos(QosHistory(int(profile.history)), int(profile.depth),
               QosReliability(int(profile.reliability)), QosDurability(int(profile.durability)),
               dur(profile.deadline), dur(profile.lifespan), QosLiveliness(int(profile.liveliness)),
               dur(profile.liveliness_lease_duration),
               bool(profile.avoid_ros_namespace_conventions))


# --------------------------------------------------------------------------- writing

class BagWriter:
    """rosbag2/MCAP writer that keeps the bag readable after a crash (see module docstring).

    ``topics`` maps topic -> message type; ``qos`` optionally maps topic -> rclpy QoSProfile
    stored as the offered QoS (``ros2 bag play`` publishes with it). ``write`` takes the raw
    CDR bytes and a log time in ns. Call ``maybe_flush()`` from a timer; ``close()`` finalizes.
    """

    def __init__(self, path, topics, *, qos=None, flush_period=0.25, custom_data=None):
        from rosbags.rosbag2 import StoragePlugin, Writer
        self.path = Path(path)
        if self.path.exists():
            raise BagError(f'{self.path}: exists already, refusing to overwrite')
        self.flush_period = float(flush_period)
        self._writer = Writer(self.path, version=ROSBAG2_VERSION,
                              storage_plugin=StoragePlugin.MCAP)
        for key, value in (custom_data or {}).items():
            self._writer.set_custom_data(str(key), str(value))
        self._writer.open()
        store = _typestore()
        self.connections = {}
        for topic, msgtype in topics.items():
            offered = [_rosbags_qos(qos[topic])] if qos and topic in qos else []
            self.connections[topic] = self._writer.add_connection(
                topic, msgtype, typestore=store, offered_qos_profiles=offered)
        self.count = 0
        self._last_log = 0
        self._last_flush = time.monotonic()
        self._dirty = False
        self._closed = False
        self._write = self._writer.write
        self.flush(force=True)

    def write(self, connection, log_time_ns, data):
        """Append one raw message; log times are clamped to be non-decreasing."""
        log_time_ns = max(log_time_ns, self._last_log)
        self._last_log = log_time_ns
        self._write(connection, log_time_ns, data)
        self.count += 1
        self._dirty = True

    def maybe_flush(self):
        if self._dirty and time.monotonic() - self._last_flush >= self.flush_period:
            self.flush()

    def flush(self, force=False):
        """Close the pending chunk, push it to the OS and refresh metadata.yaml."""
        if not (self._dirty or force) or self._closed:
            return
        storage = self._writer.storage
        chunk = getattr(storage, 'chunk', None)
        if chunk is not None and chunk.msgs:  # rosbags 0.11 McapWriter internals
            storage.close_chunk()
        storage.bio.flush()
        _write_metadata(self._writer, self._writer.path / 'metadata.yaml')
        self._dirty = False
        self._last_flush = time.monotonic()

    def counts(self):
        return {topic: self._writer.counts[c.id] for topic, c in self.connections.items()}

    def close(self):
        """Finalize: summary, footer and metadata.yaml with the final counts."""
        if not self._closed:
            self._closed = True
            self._writer.close()


def _write_metadata(writer, metapath):
    """metadata.yaml with the counts the writer has flushed (same layout as Writer.close)."""
    from rosbags.rosbag2.metadata import dump_qos_v8
    counts = dict(writer.counts)
    count = sum(counts.values())
    start = writer.min_timestamp if count else 0
    duration = max(0, writer.max_timestamp - writer.min_timestamp) if count else 0
    name = writer.storage.path.name
    info = {
        'version': writer.version,
        'storage_identifier': 'mcap',
        'relative_file_paths': [name],
        'duration': {'nanoseconds': duration},
        'starting_time': {'nanoseconds_since_epoch': start},
        'message_count': count,
        'topics_with_message_count': [
            {'topic_metadata': {'name': c.topic, 'type': c.msgtype,
                                'serialization_format': c.ext.serialization_format,
                                'offered_qos_profiles': dump_qos_v8(c.ext.offered_qos_profiles),
                                'type_description_hash': c.digest},
             'message_count': counts[c.id]}
            for c in writer.connections],
        'compression_format': '',
        'compression_mode': '',
        'files': [{'path': name, 'starting_time': {'nanoseconds_since_epoch': start},
                   'duration': {'nanoseconds': duration}, 'message_count': count}],
        'custom_data': writer.custom_data or None,
        'ros_distro': 'rosbags',
    }
    tmp = metapath.with_suffix('.yaml.tmp')
    tmp.write_text(yaml.safe_dump({'rosbag2_bagfile_information': info},
                                  default_flow_style=False), 'utf8')
    os.replace(tmp, metapath)


# --------------------------------------------------------------------------- opening

@dataclass
class BagFile:
    """A located bag: its directory (or None), MCAP file, metadata and a readable image."""
    path: Path                      # what the user named
    mcap: Path
    directory: Path | None
    metadata: dict | None           # rosbag2_bagfile_information, or None
    finalized: bool                 # the MCAP file has its footer
    image: bytes | None = None      # recovered in-memory file when not finalized
    warnings: list = field(default_factory=list)

    def stream(self):
        return io.BytesIO(self.image) if self.image is not None else open(self.mcap, 'rb')

    def metadata_counts(self):
        if not self.metadata:
            return None
        return {t['topic_metadata']['name']: int(t['message_count'])
                for t in self.metadata.get('topics_with_message_count') or []}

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
    """(end of the last whole top-level record, saw footer, number of whole chunks)."""
    pos, size, chunks = len(MCAP_MAGIC), len(data), 0
    while pos + 9 <= size:
        op = data[pos]
        (length,) = struct.unpack_from('<Q', data, pos + 1)
        end = pos + 9 + length
        if end > size:
            break
        if op == _OP_FOOTER:
            return end, True, chunks
        if op == 0x06:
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
            except (yaml.YAMLError, KeyError, TypeError) as exc:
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
    data = mcap.read_bytes()
    if not data:
        raise BagError(f'{mcap}: empty file')
    if not data.startswith(MCAP_MAGIC):
        raise BagError(f'{mcap}: not an MCAP file')
    if len(data) < 9 + len(MCAP_MAGIC) or data[len(MCAP_MAGIC)] != _OP_HEADER:
        raise BagError(f'{mcap}: truncated (no MCAP header record)')
    (_hlen,) = struct.unpack_from('<Q', data, len(MCAP_MAGIC) + 1)
    hstart = len(MCAP_MAGIC) + 9
    if hstart + 4 > len(data):
        raise BagError(f'{mcap}: truncated (no MCAP header record)')
    (plen,) = struct.unpack_from('<I', data, hstart)
    profile = data[hstart + 4:hstart + 4 + plen].decode(errors='replace')
    if profile != 'ros2':
        raise BagError(f'{mcap}: foreign MCAP file (profile {profile!r}, expected ros2)')
    bag = BagFile(path=path, mcap=mcap, directory=directory, metadata=metadata, finalized=True)
    if not data.endswith(MCAP_MAGIC) or len(data) < 2 * len(MCAP_MAGIC) + 29:
        end, footer, chunks = _scan_records(data)
        if footer:
            raise BagError(f'{mcap}: corrupt (data after the MCAP footer)')
        bag.finalized = False
        bag.image = _recovered_image(data, end)
        bag.warnings.append(
            f'{mcap}: recording was not finalized (no MCAP footer): read up to the last whole '
            f'chunk ({chunks} chunks, {len(data) - end} trailing bytes dropped)')
    if directory is not None and metadata is None:
        bag.warnings.append(f'{directory}: no metadata.yaml, reading {mcap.name} alone')
    return bag


# --------------------------------------------------------------------------- raw reading

class _MemPath:
    """Just enough of a Path for rosbags' McapReader to read an in-memory image."""

    def __init__(self, name, data):
        self.name, self._data = str(name), data

    def open(self, mode='rb'):
        return io.BytesIO(self._data)

    def __str__(self):
        return self.name


def _rosbags_reader(bag):
    """An opened rosbags reader (directory reader when possible, else the storage reader)."""
    from rosbags.rosbag2 import Reader
    from rosbags.rosbag2.storage_mcap import McapReader
    if bag.finalized:
        reader = Reader(bag.directory if bag.metadata is not None else bag.mcap)
    else:
        reader = McapReader(_MemPath(bag.mcap, bag.image))
    reader.open()
    return reader


def iter_raw(bag, topics=None, reader='rosbags'):
    """Yield (topic, msgtype, log_time_ns, raw CDR bytes) in log-time order."""
    if isinstance(bag, (str, Path)):
        bag = open_bag(bag)
    wanted = None if topics is None else set(topics)
    try:
        if reader == 'rosbags':
            rb = _rosbags_reader(bag)
            try:
                conns = [c for c in rb.connections if wanted is None or c.topic in wanted]
                if conns:
                    for conn, stamp, data in rb.messages(connections=conns):
                        yield conn.topic, conn.msgtype, stamp, data
            finally:
                rb.close()
        elif reader == 'mcap':
            from mcap.reader import make_reader
            with bag.stream() as stream:
                mr = make_reader(stream)
                for schema, channel, message in mr.iter_messages(
                        topics=None if wanted is None else sorted(wanted)):
                    yield (channel.topic, schema.name if schema else '', message.log_time,
                           message.data)
        else:
            raise ValueError(f'unknown reader {reader!r}')
    except BagError:
        raise
    except Exception as exc:  # noqa: BLE001 - any reader failure is an unusable bag
        raise BagError(f'{bag.mcap}: unreadable ({type(exc).__name__}: '
                       f'{str(exc).splitlines()[0] if str(exc) else ""})') from None


def count_messages(bag, reader='rosbags'):
    """Messages per topic actually in the file (every known connection listed, maybe 0)."""
    if isinstance(bag, (str, Path)):
        bag = open_bag(bag)
    counts = {}
    for topic, _msgtype, _t, _data in iter_raw(bag, reader=reader):
        counts[topic] = counts.get(topic, 0) + 1
    return counts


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

    @property
    def label(self):
        return self.path.name.removesuffix('.mcap')


def _rosbags_deserialize(store, raw, msgtype, bag):
    """rosbags' CDR deserializer, tolerating Fast DDS's trailing alignment padding.

    ``Typestore.deserialize_cdr`` rejects more than 3 unread bytes, but Fast-CDR aligns an
    empty float64 sequence (JointState.velocity/effort of a named vector) to 8 bytes, which
    leaves up to 8 padding bytes after the last field. Same decoder, looser tail check.
    """
    if len(raw) < 4 or bytes(raw[:2]) not in {b'\x00\x00', b'\x00\x01'}:
        raise BagError(f'{bag.mcap}: {msgtype} message with an unsupported CDR encapsulation')
    msgdef = store.get_msgdef(msgtype)
    func = msgdef.deserialize_cdr_le if raw[1] else msgdef.deserialize_cdr_be
    try:
        message, pos = func(raw[4:], 0, msgdef.cls, store)
    except Exception as exc:  # noqa: BLE001
        raise BagError(f'{bag.mcap}: undecodable {msgtype} message ({exc})') from None
    if pos + 4 + 8 < len(raw):
        raise BagError(f'{bag.mcap}: {msgtype} message longer than its type '
                       f'({len(raw)} bytes, decoded {pos + 4})')
    return message


def _iter_decoded(bag, reader, topics):
    """Yield (topic, log_time, decoded message)."""
    if reader == 'rosbags':
        store = _typestore()
        for topic, msgtype, stamp, data in iter_raw(bag, topics, 'rosbags'):
            yield topic, stamp, _rosbags_deserialize(store, data, msgtype, bag)
        return
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory
    try:
        with bag.stream() as stream:
            mr = make_reader(stream, decoder_factories=[DecoderFactory()])
            for _schema, channel, message, decoded in mr.iter_decoded_messages(
                    topics=sorted(topics)):
                yield channel.topic, message.log_time, decoded
    except BagError:
        raise
    except Exception as exc:  # noqa: BLE001
        raise BagError(f'{bag.mcap}: unreadable ({type(exc).__name__}: '
                       f'{str(exc).splitlines()[0] if str(exc) else ""})') from None


def _diag_value(text):
    try:
        number = float(text)
    except (TypeError, ValueError):
        return text
    return int(number) if number.is_integer() and 'e' not in text.lower() \
        and '.' not in text else number


def load_bag(path, reader='rosbags', check_counts=True):
    """Decode a bag's sampled topics and last diagnostics; raises BagError, warns BagWarning."""
    bag = open_bag(path)
    sampled = [t for t in node_io.SAMPLED_TOPICS]
    rows = {t: [] for t in sampled}
    diagnostics = {}
    counts = {}
    for topic, _stamp, msg in _iter_decoded(bag, reader, sampled + [node_io.DIAGNOSTICS]):
        counts[topic] = counts.get(topic, 0) + 1
        if topic == node_io.DIAGNOSTICS:
            for status in msg.status:
                diagnostics[status.name] = {kv.key: _diag_value(kv.value)
                                            for kv in status.values}
            continue
        t = (msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec) / 1e9
        if topic == node_io.STATE:
            if len(msg.position) != 1 or len(msg.velocity) != 1 or len(msg.effort) != 1:
                raise BagError(f'{bag.mcap}: malformed {topic} message at t={t:.6f} s')
            rows[topic].append((t, msg.position[0], msg.velocity[0], msg.effort[0]))
        else:
            names = FIELDS[topic]
            if tuple(msg.name) != names or len(msg.position) != len(names):
                raise BagError(f'{bag.mcap}: {topic} message at t={t:.6f} s does not have the '
                               f'layout {list(names)}')
            rows[topic].append((t, *msg.position))
    # Count every channel, also the ones we did not decode (e.g. /clock).
    if reader == 'rosbags':
        all_counts = count_messages(bag, 'rosbags') if check_counts else dict(counts)
    else:
        all_counts = count_messages(bag, 'mcap') if check_counts else dict(counts)
    counts = {**all_counts, **counts}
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
                   reader=reader, warnings=warns, missing=missing)


def repair(src, dst):
    """Write a finalized copy of a (possibly killed) bag at ``dst``; returns the counts."""
    bag = open_bag(src)
    dst = Path(dst)
    msgtypes = {}
    rows = []
    for topic, msgtype, stamp, data in iter_raw(bag):
        msgtypes.setdefault(topic, msgtype)
        rows.append((topic, stamp, data))
    writer = BagWriter(dst, msgtypes or TOPIC_TYPES, flush_period=1e9)
    for topic, stamp, data in rows:
        writer.write(writer.connections[topic], stamp, data)
    writer.close()
    return writer.counts()
