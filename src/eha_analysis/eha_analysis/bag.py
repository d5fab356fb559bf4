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

Opening (locating the files, checking they are ours, the image of a killed bag) is
:mod:`eha_analysis.bag_file`; its names are here too.

Reading. :func:`load_bag` decodes the sampled topics into numpy arrays keyed by the
:mod:`eha_common.topics` layouts, with either reader, and checks the message counts against
metadata.yaml. :func:`message_counts` / :func:`missing_samples` account for losses from the
finalised bag. Every unusable input raises :class:`BagError` with a one-line message that
names the file. This module imports no ROS Python package.
"""

from __future__ import annotations

import functools
import json
import tempfile
import warnings
from collections.abc import Callable, Iterable, Iterator, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt
from eha_common.topics import FIELDS

from eha_analysis.bag_file import MCAP_MAGIC as MCAP_MAGIC
from eha_analysis.bag_file import BagError as BagError
from eha_analysis.bag_file import BagFile as BagFile
from eha_analysis.bag_file import BagWarning as BagWarning
from eha_analysis.bag_file import _first_line as _first_line
from eha_analysis.bag_file import _scan_records as _scan_records
from eha_analysis.bag_file import as_bag
from eha_analysis.bag_file import open_bag as open_bag
from eha_common import topics as node_io

#: a bag as the functions here take it: a located bag, or its directory / .mcap path
BagLike = BagFile | str | Path
#: (topic, msgtype, log time [ns], raw CDR, the reader's own decoder of it)
RawMessage = tuple[str, str, int, bytes, Callable[[bytes], Any]]
#: the run labels the recorder stores in metadata.yaml custom_data (scoring reads them)
RUN_KEYS = ('controller', 'trajectory', 'case', 'mode')


@functools.lru_cache(maxsize=1)
def typestore() -> Any:
    """rosbags' type store of the Jazzy messages (one, cached)."""
    from rosbags.typesys import Stores, get_typestore  # local: heavy, optional (rosbags)
    return get_typestore(Stores.ROS2_JAZZY)


# --------------------------------------------------------------------------- raw reading

def _rosbags_deserialize(store: Any, msgtype: str, raw: bytes) -> Any:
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


def _no_decoder(raw: bytes) -> Any:
    """The decoder of a channel that mcap_ros2 has none for (not CDR / ros2msg)."""
    raise ValueError('no decoder for this channel\'s message encoding')


def _iter_messages(bag: BagLike, reader: str = 'rosbags',
                   topics: Iterable[str] | None = None) -> Iterator[RawMessage]:
    """Yield (topic, msgtype, log_time_ns, raw CDR, decode) in log-time order.

    ``decode(raw)`` is the reader's own deserializer (rosbags typestore / mcap_ros2).
    """
    bag = as_bag(bag)
    wanted = None if topics is None else set(topics)
    try:
        if reader == 'rosbags':
            from rosbags.rosbag2 import Reader  # local: heavy, optional reader (rosbags)
            store = typestore()
            with tempfile.TemporaryDirectory(prefix='eha_bag_') as tmp:
                target: Path = bag.mcap
                if not bag.finalized:
                    target = Path(tmp) / bag.mcap.name
                    target.write_bytes(bag.image or b'')
                elif bag.metadata is not None and bag.directory is not None:
                    target = bag.directory
                with Reader(target) as rb:
                    conns = [c for c in rb.connections if wanted is None or c.topic in wanted]
                    by_type: dict[str, Callable[[bytes], Any]] = {}
                    if conns:
                        for conn, stamp, data in rb.messages(connections=conns):
                            dec = by_type.get(conn.msgtype)
                            if dec is None:
                                dec = by_type[conn.msgtype] = functools.partial(
                                    _rosbags_deserialize, store, conn.msgtype)
                            yield conn.topic, conn.msgtype, stamp, data, dec
        elif reader == 'mcap':
            from mcap.reader import make_reader  # local: heavy, optional reader (mcap)
            from mcap_ros2.decoder import DecoderFactory  # local: as mcap (mcap_ros2)
            factory = DecoderFactory()
            decoders: dict[int, Callable[[bytes], Any]] = {}
            with bag.stream() as stream:
                mr = make_reader(stream)
                for schema, channel, message in mr.iter_messages(
                        topics=None if wanted is None else sorted(wanted)):
                    dec = decoders.get(channel.schema_id)
                    if dec is None:
                        dec = decoders[channel.schema_id] = factory.decoder_for(
                            channel.message_encoding, schema) or _no_decoder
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


def iter_raw(bag: BagLike, topics: Iterable[str] | None = None,
             reader: str = 'rosbags') -> Iterator[tuple[str, str, int, bytes]]:
    """Yield (topic, msgtype, log_time_ns, raw CDR bytes) in log-time order."""
    for topic, msgtype, stamp, data, _dec in _iter_messages(bag, reader, topics):
        yield topic, msgtype, stamp, data


def count_messages(bag: BagLike, reader: str = 'rosbags') -> dict[str, int]:
    """Messages per topic actually in the file (topics with at least one message)."""
    counts: dict[str, int] = {}
    for topic, _msgtype, _t, _data in iter_raw(bag, reader=reader):
        counts[topic] = counts.get(topic, 0) + 1
    return counts


def message_counts(path: BagLike) -> dict[str, int]:
    """{topic: messages} of a bag as it is on disk (every recorded topic, maybe 0).

    A finalised bag: metadata.yaml's counts (written at close); without metadata.yaml, or
    when the recording was not finalised (metadata.yaml then lags the file), the messages in
    the MCAP file counted (up to its last whole chunk).
    """
    bag = as_bag(path)
    meta = bag.metadata_counts()
    if bag.finalized and meta is not None:
        return meta
    counted = count_messages(bag, reader='mcap')
    return {**{t: 0 for t in (meta or {})}, **counted}


def missing_samples(path: BagLike, steps: int) -> dict[str, int]:
    """{sampled topic: samples missing of ``steps``} (0 for a complete recording)."""
    counts = message_counts(path)
    return {t: max(0, int(steps) - counts.get(t, 0)) for t in node_io.SAMPLED_TOPICS}


#: custom_data key of the samples the nodes published, JSON {topic: count} (the recorder that
#: merges spools writes it: eha_common.spool's END records)
PUBLISHED_KEY = 'published'


def lost_samples(path: BagLike) -> dict[str, int] | None:
    """{sampled topic: samples the nodes published that the bag lacks}, or None when the bag
    does not say what was published (it was not recorded through spools)."""
    bag = as_bag(path)
    try:
        published = json.loads(bag.custom_data.get(PUBLISHED_KEY, ''))
        published = {t: int(published.get(t, 0)) for t in node_io.SAMPLED_TOPICS}
    except (ValueError, TypeError, AttributeError):   # not a {topic: count} object
        return None
    counts = message_counts(bag)
    return {t: max(0, n - counts.get(t, 0)) for t, n in published.items()}


def missing_text(missing: Mapping[str, int], steps: int) -> str:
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
    series: dict[str, dict[str, npt.NDArray[np.float64]]]  # topic -> {'t': [s], field: ...}
    counts: dict[str, int]                  # topic -> messages in the file
    metadata_counts: dict[str, int] | None
    diagnostics: dict[str, dict[str, Any]]  # status name -> {key: value}, last per status
    params: dict[str, Any]
    finalized: bool
    reader: str
    warnings: list[str]
    missing: list[str]                      # sampled topics absent or empty
    custom_data: dict[str, str] = field(default_factory=dict)   # metadata.yaml custom_data

    @property
    def label(self) -> str:
        return self.path.name.removesuffix('.mcap')


def _diag_value(text: str) -> str | int | float:
    try:
        number = float(text)
    except (TypeError, ValueError):
        return text
    return int(number) if number.is_integer() and 'e' not in text.lower() \
        and '.' not in text else number


def _sample_row(topic: str, msg: Any) -> tuple[float, ...]:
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


def load_bag(path: str | Path, reader: str = 'rosbags', check_counts: bool = True) -> BagData:
    """Decode a bag's sampled topics and last diagnostics; raises BagError, warns BagWarning."""
    bag = open_bag(path)
    sampled = list(node_io.SAMPLED_TOPICS)
    rows: dict[str, list[tuple[float, ...]]] = {t: [] for t in sampled}
    diagnostics: dict[str, dict[str, Any]] = {}
    counts: dict[str, int] = {}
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
