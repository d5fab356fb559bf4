"""Writing rosbag2 (MCAP storage) bags of an EHA run: :class:`BagWriter` (the recorder's
writer, crash tolerant: eha_analysis.bag's docstring says how a killed bag stays readable),
rosbag2's ``metadata.yaml`` (:func:`metadata_document`, version 8 as Jazzy writes it, with the
publishers' offered QoS and the ``custom_data`` string map) and :func:`repair` (a finalized
copy of a killed bag). The MCAP file itself is written by
:class:`eha_analysis.mcap_writer.McapWriter`. Reading is :mod:`eha_analysis.bag`."""

from __future__ import annotations

import errno
import os
import struct
import time
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, NoReturn, Protocol

import yaml
from eha_common.topics import SAMPLED_TOPICS, TOPIC_TYPES, codec

from eha_analysis.bag import BagError, iter_raw, open_bag, typestore
from eha_analysis.mcap_writer import ZSTD_DEFAULT_LEVEL, McapWriter

ROSBAG2_VERSION = 8  # Jazzy's rosbag2 writes and reads version 8
ROS_DISTRO = 'jazzy'
#: libyaml's dumper where PyYAML has it (metadata.yaml is rewritten at every flush)
_DUMPER = getattr(yaml, 'CSafeDumper', yaml.SafeDumper)


# --------------------------------------------------------------------------- metadata.yaml

def _duration_dict(d: Any) -> dict[str, int]:
    ns = int(d.nanoseconds) if hasattr(d, 'nanoseconds') else 0
    return {'sec': ns // 1_000_000_000, 'nsec': ns % 1_000_000_000}


def qos_dict(profile: Any) -> dict[str, Any]:
    """rosbag2's QoS record of an rclpy QoSProfile (duck-typed: no rclpy import)."""
    return {'history': int(profile.history), 'depth': int(profile.depth),
            'reliability': int(profile.reliability), 'durability': int(profile.durability),
            'deadline': _duration_dict(profile.deadline),
            'lifespan': _duration_dict(profile.lifespan),
            'liveliness': int(profile.liveliness),
            'liveliness_lease_duration': _duration_dict(profile.liveliness_lease_duration),
            'avoid_ros_namespace_conventions': bool(profile.avoid_ros_namespace_conventions)}


def qos_yaml(profiles: Iterable[Any]) -> str:
    """offered_qos_profiles as metadata version 8 stores it: a YAML sequence in a string."""
    dicts = [qos_dict(p) for p in profiles]
    return str(yaml.safe_dump(dicts, default_flow_style=False, sort_keys=False)).strip() \
        if dicts else ''


def offered_yaml(offered: Any) -> str:
    """The offered_qos_profiles text of a topic: given as that text already, as one QoS
    profile (the one every publisher of the topic offers), as a list of them (one per
    publisher, as rosbag2 stores it) or None (none known: '')."""
    if offered is None:
        return ''
    if isinstance(offered, str):
        return offered
    return qos_yaml(offered if isinstance(offered, (list, tuple)) else [offered])


@dataclass(frozen=True)
class Connection:
    """One recorded topic of a :class:`BagWriter` (pass it to ``write``)."""
    id: int                 # MCAP channel id
    topic: str
    msgtype: str
    digest: str             # RIHS01 type description hash
    offered_qos: str        # metadata v8 offered_qos_profiles string


class Channel(Protocol):
    """What ``write`` takes of a connection: its MCAP channel id (a :class:`Connection`, or
    eha_analysis.bag_process's stand-in of one)."""

    @property
    def id(self) -> int: ...


@dataclass(frozen=True)
class _Snapshot:
    """What is on disk after a successful flush."""
    counts: tuple[int, ...]  # per connection, in connection order
    start: int              # first log time [ns] (0 if none)
    end: int                # last log time [ns]
    offset: int             # MCAP file size
    stamp: float | None     # header stamp [s] of the last message flushed


def metadata_document(name: str, connections: Sequence[Connection], counts: Sequence[int],
                      start: int, end: int, custom_data: Mapping[str, str]
                      ) -> dict[str, Any]:
    """rosbag2 metadata.yaml (version 8, Jazzy) of one MCAP file, as a dict."""
    total = int(sum(counts))
    duration = max(0, end - start) if total else 0
    start = start if total else 0
    info = {
        'version': ROSBAG2_VERSION,
        'storage_identifier': 'mcap',
        'duration': {'nanoseconds': duration},
        'starting_time': {'nanoseconds_since_epoch': start},
        'message_count': total,
        'topics_with_message_count': [
            {'topic_metadata': {'name': c.topic, 'type': c.msgtype,
                                'serialization_format': 'cdr',
                                'offered_qos_profiles': c.offered_qos,
                                'type_description_hash': c.digest},
             'message_count': int(n)}
            for c, n in zip(connections, counts, strict=True)],
        'compression_format': '',
        'compression_mode': '',
        'relative_file_paths': [name],
        'files': [{'path': name, 'starting_time': {'nanoseconds_since_epoch': start},
                   'duration': {'nanoseconds': duration}, 'message_count': total}],
        'custom_data': dict(custom_data),
        'ros_distro': ROS_DISTRO,
    }
    return {'rosbag2_bagfile_information': info}


def _stamp_of(data: Any) -> float | None:
    """header.stamp (or Clock.clock) [s] of a CDR message: its first field; None if unknown."""
    try:
        if bytes(data[:2]) != b'\x00\x01':
            return None
        sec, nsec = struct.unpack_from('<iI', data, 4)
        stamp: float = sec + nsec * 1e-9
        return stamp
    except (struct.error, TypeError):
        return None


# --------------------------------------------------------------------------- writing

class BagWriter:
    """rosbag2/MCAP writer that keeps the bag readable after a crash (see module docstring).

    ``topics`` maps topic -> message type; ``qos`` optionally maps topic -> what the topic's
    *publishers* offer (rosbag2's ``offered_qos_profiles``, which ``ros2 bag play`` offers
    again; not the recorder's own subscription): an rclpy QoSProfile, a list of them (one per
    publisher) or their ``qos_yaml`` text (:func:`offered_yaml`); ``custom_data`` is stored
    in metadata.yaml (string -> string; scoring reads the run labels RUN_KEYS from it).
    ``compression``: the MCAP chunks' compression, 'zstd' (default) or '' (none), at zstd
    ``level`` (default mcap_writer.ZSTD_DEFAULT_LEVEL, 1: rosbag2's ``zstd_fast`` preset with
    ``compressionLevel: Default`` in its storage config; ``ZSTD_FAST_LEVEL``, -5, is the
    preset's own level: larger bags for about the same CPU, docs/scale.md). Every
    message's MCAP sequence is 0, as rosbag2's MCAP storage writes it. As with rosbag2's
    MCAP presets, metadata.yaml's ``compression_format`` and ``compression_mode`` stay '' (they name
    rosbag2's own file or message compression, which compresses around the storage; chunk
    compression is the storage's, in the MCAP file).

    Tags. A sample of a sampled topic in the nodes' own layout is kept with its tag blanked
    (``header.frame_id`` sixteen '0', what a node without a run key publishes; stamp and
    values the bytes as given), unless ``keep_tags``: the tag is a MAC of the sample under
    the run's key, which authenticates it between the run's processes and which the
    recorder checks on receipt; the key dies with the run, so a stored tag could never be
    checked again, and it is 16 incompressible bytes a message (a quarter of a compressed
    bag). ``eha replay`` signs the samples again with the key of the run it feeds
    (eha_bringup.replay; docs/scale.md, "Bags as rosbag2 writes them").
    ``write`` takes the raw CDR bytes and a log time in ns. Call ``maybe_flush()`` from a
    timer; ``close()`` finalizes. OSErrors become :class:`BagError`.

    ``path`` is a new directory, or an existing *empty* one (a directory the caller claimed
    atomically beforehand, as the bringup does with ``os.mkdir``); a non-empty directory or
    any other existing path (a file) is refused with :class:`BagError`.
    """

    def __init__(self, path: str | os.PathLike[str], topics: Mapping[str, str], *,
                 qos: Mapping[str, Any] | None = None, flush_period: float = 0.25,
                 custom_data: Mapping[str, Any] | None = None, chunk_size: int = 1024 * 1024,
                 compression: str = 'zstd', level: int | None = ZSTD_DEFAULT_LEVEL,
                 keep_tags: bool = False) -> None:
        self.path = Path(path)
        claimed = self.path.is_dir() and not self.path.is_symlink()
        if claimed:
            try:
                claimed = not any(self.path.iterdir())
            except OSError as exc:
                raise BagError(f'{self.path}: cannot read the directory '
                               f'({exc.strerror or exc})') from None
            if not claimed:
                raise BagError(f'{self.path}: exists already and is not empty, refusing to '
                               'overwrite')
        elif os.path.lexists(self.path):
            raise BagError(f'{self.path}: exists already, refusing to overwrite')
        self.flush_period = float(flush_period)
        self.custom_data = {str(k): str(v) for k, v in (custom_data or {}).items()}
        self.mcap_path = self.path / f'{self.path.name}.mcap'
        self.metadata_path = self.path / 'metadata.yaml'
        self.count = 0
        self._closed = False
        self._error: BagError | None = None
        self._last_log = 0
        self._start: int | None = None
        self._last_data: bytes | None = None
        self._dirty = False
        self._flushed = self._on_disk = _Snapshot((), 0, 0, 0, None)
        store = typestore()
        self.connections: dict[str, Connection] = {}
        try:
            if not claimed:
                self.path.mkdir(parents=True)
            self._file = open(self.mcap_path, 'wb')  # noqa: SIM115 - closed in close()/_fail()
            self._mcap = McapWriter(self._file, chunk_size=int(chunk_size),
                                    compression=compression, level=level)
            self._mcap.start(profile='ros2', library='eha_analysis.bag (eha_analysis.mcap_writer)')
            schemas: dict[str, tuple[int, str]] = {}
            for topic, msgtype in topics.items():
                if msgtype not in schemas:
                    text, _md5 = store.generate_msgdef(msgtype, ros_version=2)
                    schemas[msgtype] = (self._mcap.register_schema(
                        name=msgtype, encoding='ros2msg', data=text.encode()),
                        store.hash_rihs01(msgtype))
                schema_id, digest = schemas[msgtype]
                offered = offered_yaml(qos.get(topic) if qos else None)
                cid = self._mcap.register_channel(
                    topic=topic, message_encoding='cdr', schema_id=schema_id,
                    metadata={'offered_qos_profiles': offered, 'topic_type_hash': digest})
                self.connections[topic] = Connection(cid, topic, msgtype, digest, offered)
        except OSError as exc:
            raise BagError(f'{self.path}: cannot create the bag ({exc.strerror or exc})') \
                from None
        self._order = list(self.connections.values())
        self._counts = [0] * (max((c.id for c in self._order), default=0) + 1)
        #: per channel id: what the bag keeps of a message (the tag blanked), None: as given
        self._kept: list[Callable[[bytes], bytes] | None] = [None] * len(self._counts)
        if not keep_tags:
            for c in self._order:
                if c.topic in SAMPLED_TOPICS:
                    self._kept[c.id] = codec(c.topic).unsigned
        self.flush(force=True)

    def write(self, connection: Channel, log_time_ns: int, data: bytes) -> None:
        """Append one raw message; log times are clamped to be non-decreasing."""
        self.write_batch(((connection, data),), log_time_ns)

    def write_batch(self, items: Sequence[tuple[Channel, bytes]], log_time_ns: int) -> int:
        """Append (connection, raw message) pairs received at ``log_time_ns`` (clamped to be
        non-decreasing), in order; -> how many."""
        if self._error is not None:
            raise self._error
        if not items:
            return 0
        if log_time_ns < self._last_log:
            log_time_ns = self._last_log
        self._last_log = log_time_ns
        if self._start is None:
            self._start = log_time_ns
        kept = self._kept
        pairs = []
        for c, data in items:
            keep = kept[c.id]
            pairs.append((c.id, data if keep is None else keep(data)))
        try:
            self._mcap.add_messages(pairs, log_time_ns, None)     # sequence 0, as rosbag2
        except OSError as exc:
            self._fail(exc)
        counts = self._counts
        for cid, _ in pairs:
            counts[cid] += 1
        self.count += len(pairs)
        self._last_data = pairs[-1][1]
        self._dirty = True
        return len(pairs)

    def maybe_flush(self) -> None:
        if self._dirty and time.monotonic() - self._last_flush >= self.flush_period:
            self.flush()

    def flush(self, force: bool = False) -> None:
        """Close the pending chunk, push it to the OS and refresh metadata.yaml."""
        self._last_flush = time.monotonic()
        if not (self._dirty or force) or self._closed or self._error is not None:
            return
        try:
            self._mcap.flush()
            offset = self._file.tell()
        except OSError as exc:
            self._fail(exc)
        self._flushed = self._snapshot(offset)
        self._dirty = False
        try:
            self._write_metadata(self._flushed)
        except OSError as exc:
            self._fail(exc)

    def _snapshot(self, offset: int) -> _Snapshot:
        return _Snapshot(tuple(self._counts[c.id] for c in self._order), self._start or 0,
                         self._last_log, offset,
                         _stamp_of(self._last_data) if self._last_data is not None else None)

    def _write_metadata(self, snap: _Snapshot) -> None:
        """Replace metadata.yaml atomically; ``_on_disk`` is the snapshot it describes."""
        doc = metadata_document(self.mcap_path.name, self._order, snap.counts or
                                (0,) * len(self._order), snap.start, snap.end,
                                self.custom_data)
        tmp = self.metadata_path.with_name('metadata.yaml.tmp')
        try:
            tmp.write_text(yaml.dump(doc, Dumper=_DUMPER, default_flow_style=False,
                                     sort_keys=False), 'utf8')
            os.replace(tmp, self.metadata_path)
            self._on_disk = snap
        except OSError:
            try:
                tmp.unlink(missing_ok=True)
            except OSError:
                pass
            raise

    def _fail(self, exc: OSError) -> NoReturn:
        """Keep the bag up to the last flush, remember and raise one BagError.

        The MCAP file is cut back to the last complete chunk and metadata.yaml rewritten with
        its counts; if the disk does not take metadata.yaml either, the file is cut back
        further, to the flush the metadata.yaml on disk describes: the two always agree.
        """
        kept = self._flushed
        try:
            self._file.close()
        except OSError:
            pass
        try:
            os.truncate(self.mcap_path, kept.offset)
            if kept is not self._on_disk:
                self._write_metadata(kept)
        except OSError:
            kept = self._on_disk
            try:
                os.truncate(self.mcap_path, kept.offset)
            except OSError:
                pass
        self._flushed = kept
        what = 'disk full' if exc.errno in (errno.ENOSPC, errno.EDQUOT) else 'write error'
        upto = f't = {kept.stamp:.3f} s' if kept.stamp is not None else 't = 0 (no message)'
        self._error = BagError(f'{what}: {self.path}: {exc.strerror or exc} (bag kept up to '
                               f'{upto}, {sum(kept.counts)} messages)')
        raise self._error from None

    @property
    def error(self) -> BagError | None:
        """The BagError that stopped the writer, or None."""
        return self._error

    def counts(self) -> dict[str, int]:
        """Messages per topic written (after a failure: kept on disk)."""
        if self._error is not None:
            return {c.topic: n for c, n in zip(self._order, self._flushed.counts or
                                               (0,) * len(self._order), strict=True)}
        return {c.topic: self._counts[c.id] for c in self._order}

    def close(self) -> None:
        """Finalize: summary, footer and metadata.yaml with the final counts.

        Raises BagError once if finishing the file fails; never after an earlier BagError.
        """
        if self._closed:
            return
        self._closed = True
        if self._error is not None:
            return
        try:
            self._mcap.finish()
            offset = self._file.tell()
            self._file.close()
        except OSError as exc:
            self._fail(exc)
        self._flushed = self._snapshot(offset)
        try:
            self._write_metadata(self._flushed)
        except OSError as exc:
            self._fail(exc)



def repair(src: str | os.PathLike[str], dst: str | os.PathLike[str]) -> dict[str, int]:
    """Write a finalized copy of a (possibly killed) bag at ``dst``; returns the counts."""
    bag = open_bag(src)
    dst = Path(dst)
    msgtypes: dict[str, str] = {}
    rows: list[tuple[str, int, bytes]] = []
    for topic, msgtype, stamp, data in iter_raw(bag):
        msgtypes.setdefault(topic, msgtype)
        rows.append((topic, stamp, data))
    writer = BagWriter(dst, msgtypes or TOPIC_TYPES, flush_period=1e9,
                       custom_data=bag.custom_data)
    for topic, stamp, data in rows:
        writer.write(writer.connections[topic], stamp, data)
    writer.close()
    return writer.counts()
