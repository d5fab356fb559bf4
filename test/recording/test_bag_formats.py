"""The bag format through the libraries' public APIs (fails if an upgrade of rosbags, mcap or
mcap-ros2-support breaks it), custom_data, loss accounting, no ROS offline, disk full."""

import dataclasses
import errno
import json
import os
import subprocess
import sys
import uuid
from pathlib import Path

import numpy as np
import pytest
import yaml
from conftest import HERE, eha
from synth import make_bag

from eha_analysis import bag as bagmod
from eha_analysis import bag_writer, scoring
from eha_common import topics as node_io

RUN = {'controller': 'bsmcdo', 'trajectory': 'ramp', 'case': 'case1', 'mode': 'realtime',
       'layout': 'composed', 'gains': json.dumps({'k1': 1.0}), 'plant': json.dumps({'m': 2}),
       'software_version': 'test'}


def _same(a, b):
    """A rosbags message equals an mcap_ros2 one, field by field (rosbags' field names)."""
    if dataclasses.is_dataclass(a):
        return all(_same(getattr(a, f.name), getattr(b, f.name))
                   for f in dataclasses.fields(a)
                   if f.name != '__msgtype__' and not f.name.isupper())
    if hasattr(a, 'tolist'):
        a = a.tolist()
    if isinstance(a, (list, tuple)):
        b = list(b.tolist() if hasattr(b, 'tolist') else b)
        return len(a) == len(b) and all(_same(x, y) for x, y in zip(a, b, strict=True))
    return a == b


def test_public_readers_read_every_message_and_the_metadata(tmp_path):
    """BagWriter -> rosbags.rosbag2.Reader + deserialize_cdr and mcap make_reader +
    mcap_ros2 DecoderFactory: the same messages, the metadata counts, custom_data."""
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory
    from rosbags.rosbag2 import Reader
    from rosbags.typesys import Stores, get_typestore
    path = tmp_path / 'fmt'
    info = make_bag(path, n=400, custom_data=RUN)
    store = get_typestore(Stores.ROS2_JAZZY)
    with Reader(path) as reader:
        assert {c.topic: c.msgcount for c in reader.connections} == info['counts']
        assert reader.message_count == sum(info['counts'].values())
        rb = [(c.topic, t, bagmod._rosbags_deserialize(store, c.msgtype, raw))
              for c, t, raw in reader.messages()]
    with open(path / 'fmt.mcap', 'rb') as f:
        mr = make_reader(f, decoder_factories=[DecoderFactory()])
        summary = mr.get_summary()
        mc = [(ch.topic, m.log_time, dec) for _s, ch, m, dec in mr.iter_decoded_messages()]
    assert summary.statistics.message_count == len(rb) == len(mc)
    assert {s.encoding for s in summary.schemas.values()} == {'ros2msg'}
    assert {c.message_encoding for c in summary.channels.values()} == {'cdr'}
    for (ta, la, a), (tb, lb, b) in zip(rb, mc, strict=True):
        assert (ta, la) == (tb, lb)
        assert _same(a, b), ta
    states = [m for t, _, m in rb if t == node_io.STATE]
    assert [s.position[0] for s in states] == pytest.approx(list(info['z']), abs=0)
    doc = yaml.safe_load((path / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    assert doc['version'] == 8 and doc['storage_identifier'] == 'mcap'
    assert doc['custom_data'] == RUN
    assert doc['message_count'] == len(rb)
    assert bagmod.message_counts(path) == info['counts']


def test_labels_from_custom_data_first(tmp_path):
    path = tmp_path / 'unnamed'
    make_bag(path, n=200, custom_data=RUN, params=True)  # params.yaml says proposed/vfs/...
    s, data = scoring.score_bag(path)
    assert data.custom_data == RUN
    assert (s['controller'], s['trajectory'], s['case'], s['mode']) == \
        ('bsmcdo', 'ramp', 'case1', 'realtime')
    only_params = tmp_path / 'other'
    make_bag(only_params, n=200)
    s, _ = scoring.score_bag(only_params)
    assert (s['controller'], s['trajectory'], s['case'], s['mode']) == \
        ('proposed', 'vfs', 'case2', 'lockstep')


def test_missing_text_says_what_is_missing_and_names_no_complete_topic():
    steps = 30000
    missing = {t: 0 for t in node_io.SAMPLED_TOPICS}
    missing[node_io.ALARM] = 1088
    assert bagmod.missing_text(missing, steps) == \
        f'lacks 1088 of 30000 samples on {node_io.ALARM}'
    missing[node_io.STATE] = steps
    text = bagmod.missing_text(missing, steps)
    assert text == f'lacks 30000 of 30000 samples (all) on {node_io.STATE}, 1088 of 30000 ' \
                   f'on {node_io.ALARM}'
    for t in node_io.SAMPLED_TOPICS:
        assert (t in text) == (t in (node_io.STATE, node_io.ALARM)), t
    assert bagmod.missing_text({t: 0 for t in node_io.SAMPLED_TOPICS}, steps) == ''


def test_missing_samples_complete_and_with_a_gap(tmp_path):
    full = tmp_path / 'full'
    make_bag(full, n=300)
    assert bagmod.missing_samples(full, 300) == {t: 0 for t in node_io.SAMPLED_TOPICS}
    gap = tmp_path / 'gap'
    make_bag(gap, n=300, drop=range(100, 117))
    assert bagmod.missing_samples(gap, 300) == {t: 17 for t in node_io.SAMPLED_TOPICS}
    assert bagmod.missing_text(bagmod.missing_samples(full, 300), 300) == ''
    counts = bagmod.message_counts(gap)
    assert counts[node_io.STATE] == 283 and counts[node_io.CLOCK] == 300
    # without metadata.yaml: counted from the MCAP file
    (gap / 'metadata.yaml').unlink()
    assert bagmod.message_counts(gap)[node_io.STATE] == 283



def test_lost_samples_count_against_what_was_published_not_the_steps(tmp_path):
    # a spooled real-time run: the nodes published 283 samples a topic (17 periods
    # skipped) and the bag holds them, but the monitor published 286 alarms
    published = {t: 283 for t in node_io.SAMPLED_TOPICS}
    bag = tmp_path / 'spooled'
    make_bag(bag, n=300, drop=range(100, 117),
             custom_data={bagmod.PUBLISHED_KEY: json.dumps({**published,
                                                             node_io.ALARM: 286})})
    lost = bagmod.lost_samples(bag)
    assert lost == {t: (3 if t == node_io.ALARM else 0) for t in node_io.SAMPLED_TOPICS}
    assert bagmod.missing_samples(bag, 300)[node_io.STATE] == 17     # of the steps
    # a bag that does not say what was published (not spooled): unknown, not zero
    plain = tmp_path / 'plain'
    make_bag(plain, n=30)
    assert bagmod.lost_samples(plain) is None
    bad = tmp_path / 'bad'
    make_bag(bad, n=30, custom_data={bagmod.PUBLISHED_KEY: 'not json'})
    assert bagmod.lost_samples(bad) is None

BLOCKER = r'''
import importlib.abc, sys
BLOCKED = ('rclpy', 'rosidl', 'rpyutils', 'builtin_interfaces', 'ament_index_python',
           'rosgraph_msgs', 'launch')
class Block(importlib.abc.MetaPathFinder):
    def find_spec(self, name, path=None, target=None):
        top = name.split('.')[0]
        if top.startswith(BLOCKED) or top.endswith(('_msgs', '_srvs', '_interfaces')):
            raise ImportError(f'blocked ROS package {name}')
        return None
sys.meta_path.insert(0, Block())
import json
from eha_analysis import bag, metrics, plots, report, scoring
from eha_bringup.commands import score as score_cmd
s, data = scoring.score_bag(sys.argv[1])
report.write_report([(s, data)], sys.argv[2])
ros = sorted(m for m in sys.modules if m.split('.')[0].startswith(BLOCKED)
             or m.split('.')[0].endswith(('_msgs', '_srvs')))
print(json.dumps({'controller': s['controller'], 'erms': s['tracking']['full']['erms'],
                  'ros': ros}))
'''


def test_offline_analysis_imports_no_ros(tmp_path):
    path = tmp_path / 'dbc_vfs_case2'
    make_bag(path, n=1500, controller='dbc', params=False)
    r = subprocess.run([sys.executable, '-c', BLOCKER, str(path), str(tmp_path / 'rep')],
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    out = json.loads(r.stdout.strip().splitlines()[-1])
    assert out['ros'] == [] and out['controller'] == 'dbc'
    assert out['erms'] > 0 and (tmp_path / 'rep' / 'report.md').is_file()


def test_score_plots_on_a_file_is_one_line_before_the_table(tmp_path):
    path = tmp_path / 'b'
    make_bag(path, n=200)
    target = tmp_path / 'afile'
    target.write_text('x')
    r = eha('score', '--plots', target, path)
    assert r.returncode == 2 and r.stdout == ''
    assert len(r.stderr.strip().splitlines()) == 1 and 'not a directory' in r.stderr


def test_malformed_message_is_one_bag_error(tmp_path, write_malformed_bag):
    path = tmp_path / 'bad'
    write_malformed_bag(path, (node_io.REFERENCE, 9, node_io.encode_state(0.01, 0, 0, 0)))
    for reader in ('rosbags', 'mcap'):
        with pytest.raises(bagmod.BagError, match='malformed') as err:
            scoring.score_bag(path, reader=reader)
        assert '\n' not in str(err.value) and str(path) in str(err.value)
    r = eha('score', path)
    assert r.returncode == 2 and len(r.stderr.strip().splitlines()) == 1, r.stderr


def _fill_until_error(writer, conn, payload):
    for k in range(10**7):
        writer.write(conn, k, payload)
        if k % 500 == 0:
            writer.flush()


def _check_kept(path, err):
    msg = str(err)
    assert msg.startswith('disk full: ') and '\n' not in msg and 'bag kept up to t = ' in msg
    meta = bagmod.message_counts(path)          # metadata.yaml (not finalized -> counted)
    doc = yaml.safe_load((path / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    promised = {t['topic_metadata']['name']: t['message_count']
                for t in doc['topics_with_message_count']}
    for reader in ('rosbags', 'mcap'):
        counts = bagmod.count_messages(path, reader=reader)
        assert counts.get(node_io.STATE, 0) == promised[node_io.STATE] > 0
    assert meta[node_io.STATE] == promised[node_io.STATE]


def test_disk_full_simulated(tmp_path, monkeypatch):
    """A file object that raises ENOSPC once the 'disk' holds 60 kB."""
    import builtins
    real_open = builtins.open

    class Full:
        def __init__(self, f):
            self.f, self.n = f, 0

        def write(self, data):
            if self.n + len(data) > 60_000:
                raise OSError(errno.ENOSPC, 'No space left on device')
            self.n += len(data)
            return self.f.write(data)

        def __getattr__(self, name):
            return getattr(self.f, name)

    def fake_open(file, mode='r', *a, **k):
        f = real_open(file, mode, *a, **k)
        return Full(f) if str(file).endswith('.mcap') and 'w' in mode else f
    monkeypatch.setattr(builtins, 'open', fake_open)
    path = tmp_path / 'full'
    w = bag_writer.BagWriter(path, {node_io.STATE: node_io.JOINT_STATE})
    payload = node_io.encode_state(0.5, 1, 2, 3)
    with pytest.raises(bagmod.BagError) as err:
        _fill_until_error(w, w.connections[node_io.STATE], payload)
    w.close()                       # no second error
    w.close()
    monkeypatch.undo()
    _check_kept(path, err.value)
    assert w.counts()[node_io.STATE] == bagmod.message_counts(path)[node_io.STATE]


def test_disk_full_on_a_tiny_tmpfs(tmp_path):
    mnt = tmp_path / 'tiny'
    mnt.mkdir()
    if os.geteuid() != 0:
        pytest.skip('mounting a tmpfs needs root')
    r = subprocess.run(['mount', '-t', 'tmpfs', '-o', 'size=200k', 'tmpfs', str(mnt)],
                       capture_output=True, text=True)
    if r.returncode != 0:
        pytest.skip(f'mount -t tmpfs not permitted here: {r.stderr.strip()}')
    try:
        path = mnt / f'bag_{uuid.uuid4().hex[:6]}'
        w = bag_writer.BagWriter(path, {node_io.STATE: node_io.JOINT_STATE})
        with pytest.raises(bagmod.BagError) as err:
            _fill_until_error(w, w.connections[node_io.STATE],
                              node_io.encode_state(0.25, 1, 2, 3))
        w.close()
        _check_kept(path, err.value)
        s = eha('score', path)
        assert s.returncode == 0, s.stderr
    finally:
        subprocess.run(['umount', '-l', str(mnt)], capture_output=True)


def test_helpers_exist():
    assert HERE.is_dir() and Path(bagmod.__file__).name == 'bag.py'


def _drive_mcap(writer, seed, batched):
    """The same calls to an MCAP writer: schemas, channels, messages in batches of 1-5 with
    repeated and increasing log times, flushes; several chunks."""
    import random
    rng = random.Random(seed)
    writer.start(profile='ros2', library='test')
    schemas = [writer.register_schema(name=f'p/msg/M{i}', encoding='ros2msg',
                                      data=f'float64 x{i}\n'.encode()) for i in range(2)]
    channels = [writer.register_channel(topic=f'/t{i}', message_encoding='cdr',
                                        schema_id=schemas[i % 2],
                                        metadata={'offered_qos_profiles': 'q' * i, 'k': 'v'})
                for i in range(5)]
    seq, t = 0, 10**9
    for step in range(2000):
        t += rng.randint(0, 2)
        items = [(rng.choice(channels), rng.randbytes(rng.randint(0, 300)))
                 for _ in range(rng.randint(1, 5))]
        if batched:
            writer.add_messages(items, t, seq)
        else:
            for j, (cid, data) in enumerate(items):
                writer.add_message(cid, t, data, t, seq + j)
        seq += len(items)
        if step % 600 == 599:
            writer.flush()
    writer.finish()


@pytest.mark.parametrize('seed', [0, 1])
def test_lean_mcap_writer_writes_the_bytes_of_the_mcap_package(seed):
    """eha_analysis.mcap_writer against mcap.writer.Writer (no compression): byte for byte,
    in batches and one message at a time."""
    import io

    from eha_analysis.mcap_writer import McapWriter
    from mcap.writer import CompressionType, Writer
    ref = io.BytesIO()
    _drive_mcap(Writer(ref, chunk_size=20000, compression=CompressionType.NONE), seed, False)
    for batched in (True, False):
        ours = io.BytesIO()
        _drive_mcap(McapWriter(ours, chunk_size=20000), seed, batched)
        assert ours.getvalue() == ref.getvalue()
    from mcap.reader import make_reader
    summary = make_reader(io.BytesIO(ref.getvalue())).get_summary()
    assert len(summary.chunk_indexes) > 5 and summary.statistics.message_count > 5000


@pytest.mark.parametrize('seed', [0, 1])
def test_zstd_chunks_are_the_bytes_of_the_mcap_package_at_its_level(seed):
    """compression='zstd' at the mcap package's level (zstandard's default, 3): the bytes of
    mcap.writer.Writer(compression=ZSTD), chunk records and chunk indexes included."""
    import io

    from eha_analysis.mcap_writer import McapWriter
    from mcap.writer import CompressionType, Writer
    ref = io.BytesIO()
    _drive_mcap(Writer(ref, chunk_size=20000, compression=CompressionType.ZSTD), seed, False)
    ours = io.BytesIO()
    _drive_mcap(McapWriter(ours, chunk_size=20000, compression='zstd', level=3), seed, True)
    assert ours.getvalue() == ref.getvalue()
    with pytest.raises(ValueError, match='lz4'):
        McapWriter(io.BytesIO(), compression='lz4')


@pytest.mark.filterwarnings("ignore:.*partial bag, missing topics")
def test_bags_have_zstd_chunks_and_the_publishers_offered_qos(tmp_path):
    """BagWriter's default: zstd chunks (their level: test_recorded_bags_read_the_same_by_
    every_reader), smaller than the uncompressed bag, read the same by rosbags, mcap and the
    streaming scorer; the offered_qos_profiles of each topic are the QoS given for its
    publishers (one profile or one per publisher) in the channel metadata and in
    metadata.yaml, and compression_format/compression_mode are '' as rosbag2 writes them for
    storage-level (MCAP chunk) compression."""
    from eha_analysis.mcap_writer import ZSTD_FAST_LEVEL
    from mcap.reader import make_reader
    from rclpy.qos import QoSProfile
    from rosbags.rosbag2 import Reader

    from eha_analysis import stream
    from eha_common import qos
    assert ZSTD_FAST_LEVEL == -5
    offered = {tp: qos.offered_qos(tp, 'lockstep') for tp in node_io.TOPIC_TYPES}
    offered[node_io.DIAGNOSTICS] = [qos.DIAGNOSTICS_QOS, QoSProfile(depth=7)]
    plain, packed = tmp_path / 'plain', tmp_path / 'packed'
    for path, compression in ((plain, ''), (packed, 'zstd')):
        w = bag_writer.BagWriter(path, {tp: node_io.TOPIC_TYPES[tp] for tp in offered},
                             qos=offered, compression=compression)
        for k in range(3000):
            tk = k * 1e-3
            ns = k * 1_000_000 + 10**9
            w.write(w.connections[node_io.STATE], ns, node_io.encode_state(
                tk, 0.01 * np.sin(tk), 0.0, 1.0))
            w.write(w.connections[node_io.COMMAND], ns, node_io.encode_vector(
                node_io.COMMAND, tk, [np.sin(3 * tk), 0.0, 0.1, 0.2]))
        w.close()
    size = {p.name: (p / f'{p.name}.mcap').stat().st_size for p in (plain, packed)}
    assert size['packed'] < size['plain'] / 2, size
    with open(packed / 'packed.mcap', 'rb') as f:
        summary = make_reader(f).get_summary()
    assert {c.compression for c in summary.chunk_indexes} == {'zstd'}
    by_topic = {c.topic: c.metadata['offered_qos_profiles'] for c in summary.channels.values()}
    doc = yaml.safe_load((packed / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    assert doc['compression_format'] == '' and doc['compression_mode'] == ''
    for t in doc['topics_with_message_count']:
        m = t['topic_metadata']
        assert m['offered_qos_profiles'] == by_topic[m['name']]
        profiles = yaml.safe_load(m['offered_qos_profiles'])
        want = offered[m['name']]
        want = want if isinstance(want, list) else [want]
        assert [p['depth'] for p in profiles] == [q.depth for q in want]
        assert all(p['reliability'] == 1 for p in profiles)      # reliable
    assert yaml.safe_load(by_topic[node_io.STATE])[0]['depth'] == qos.CONTROL_QOS.depth != \
        qos.RECORDER_QOS.depth
    for path in (plain, packed):
        with Reader(path) as reader:
            raw = [(c.topic, t, bytes(d)) for c, t, d in reader.messages()]
        with open(path / f'{path.name}.mcap', 'rb') as f:
            mc = [(ch.topic, m.log_time, bytes(m.data))
                  for _s, ch, m in make_reader(f).iter_messages()]
        assert raw == mc and len(raw) == 6000
    a = bagmod.load_bag(plain, check_counts=False)
    b = bagmod.load_bag(packed, check_counts=False)
    s = stream.BagStream(packed, check_counts=False)
    streamed = [batch[node_io.STATE]['t'] for batch in s.batches() if node_io.STATE in batch]
    for topic in (node_io.STATE, node_io.COMMAND):
        assert {k: v.tolist() for k, v in a.series[topic].items()} == \
            {k: v.tolist() for k, v in b.series[topic].items()}
    assert np.concatenate(streamed).tolist() == b.series[node_io.STATE]['t'].tolist()


def _chunks(mcap_path):
    """(compression, stored records, uncompressed size) of every chunk record of a file."""
    import struct
    data, pos, out = mcap_path.read_bytes(), len(bagmod.MCAP_MAGIC), []
    while pos + 9 <= len(data):
        op, length = struct.unpack_from('<BQ', data, pos)
        if op == 0x06:
            body = data[pos + 9:pos + 9 + length]
            (usize,) = struct.unpack_from('<Q', body, 16)
            (clen,) = struct.unpack_from('<I', body, 28)
            (rlen,) = struct.unpack_from('<Q', body, 32 + clen)
            out.append((body[32:32 + clen].decode(), body[40 + clen:40 + clen + rlen], usize))
        if op == 0x02:
            break
        pos += 9 + length
    return out


@pytest.mark.filterwarnings("ignore:.*partial bag, missing topics")
def test_recorded_bags_read_the_same_by_every_reader(tmp_path):
    """The bags' settings (BagWriter's defaults: zstd level 1 chunks, each with its message
    indexes, every sequence 0 as rosbag2 writes it) on a bag shaped like a recording (the
    nodes' signed layout, several chunks, /clock and /diagnostics serialized by rclpy): rosbags,
    mcap + mcap_ros2, the project's streaming reader and both in-memory readers read the same
    messages, and the streamed scores equal the in-memory ones of either reader."""
    import zstandard
    from eha_analysis.mcap_writer import ZSTD_DEFAULT_LEVEL
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory
    from rosbags.rosbag2 import Reader
    from test_streaming import assert_same_scores

    from eha_analysis import stream
    path = tmp_path / 'rec'
    make_bag(path, n=3000, signed=True, chunk_size=200_000)
    mcap_path = path / 'rec.mcap'
    # the format: every chunk zstd at level 1 (its bytes are zstandard's at that level)
    assert ZSTD_DEFAULT_LEVEL == 1
    chunks = _chunks(mcap_path)
    assert len(chunks) > 5
    level1 = zstandard.ZstdCompressor(level=1)
    for compression, stored, usize in chunks:
        records = zstandard.ZstdDecompressor().decompress(stored, max_output_size=usize)
        assert compression == 'zstd' and level1.compress(records) == stored
    with open(mcap_path, 'rb') as f:
        mr = make_reader(f, decoder_factories=[DecoderFactory()])
        summary = mr.get_summary()
        assert all(ci.message_index_offsets and ci.message_index_length > 0
                   for ci in summary.chunk_indexes)       # rosbags finds the chunks by them
        mc = [(ch.topic, m.log_time, bytes(m.data), m.sequence, dec)
              for _s, ch, m, dec in mr.iter_decoded_messages()]
    assert {seq for *_, seq, _dec in mc} == {0}
    store = bagmod.typestore()
    with Reader(path) as reader:
        rb = [(c.topic, t, bytes(raw), bagmod._rosbags_deserialize(store, c.msgtype, raw))
              for c, t, raw in reader.messages()]
    assert len(rb) == summary.statistics.message_count == 8 * 3000 + 3000 + 1
    assert [r[:3] for r in rb] == [m[:3] for m in mc]
    assert all(_same(r[3], m[4]) for r, m in zip(rb, mc, strict=True))
    ours = list(stream.BagStream(path).raw())
    assert [(tp, t, d) for tp, _type, t, d in ours] == [r[:3] for r in rb]
    # the decoded series: in memory with either reader, streamed; the scores
    a = bagmod.load_bag(path, reader='rosbags')
    b = bagmod.load_bag(path, reader='mcap')
    assert a.counts == b.counts and a.diagnostics == b.diagnostics
    for topic in node_io.SAMPLED_TOPICS:
        assert {k: v.tolist() for k, v in a.series[topic].items()} == \
            {k: v.tolist() for k, v in b.series[topic].items()}
    new, _run = scoring.score_stream(path)
    assert new['samples'] == 3000
    assert_same_scores(new, scoring.score_data(a))
    assert_same_scores(new, scoring.score_data(b))


def test_without_message_indexes_rosbags_reads_no_message(tmp_path):
    """Why the bags keep their message indexes (16 bytes per message): McapWriter
    ``message_index=False`` (rosbag2's noMessageIndex) writes a valid file that mcap and the
    streaming reader read whole, but rosbags finds a channel's chunks through the message
    indexes and reads none of its messages."""
    import shutil

    from eha_analysis.mcap_writer import McapWriter
    from mcap.reader import make_reader
    from rosbags.rosbag2 import Reader

    from eha_analysis import stream
    src = tmp_path / 'src'
    make_bag(src, n=500, signed=True, chunk_size=30_000)
    with open(src / 'src.mcap', 'rb') as f:
        mr = make_reader(f)
        summary = mr.get_summary()
        msgs = [(ch.id, m.log_time, bytes(m.data)) for _s, ch, m in mr.iter_messages()]
    dst = tmp_path / 'dst'
    dst.mkdir()
    shutil.copy(src / 'metadata.yaml', dst / 'metadata.yaml')
    (dst / 'metadata.yaml').write_text((src / 'metadata.yaml').read_text().replace(
        'src.mcap', 'dst.mcap'))
    with open(dst / 'dst.mcap', 'wb') as f:
        w = McapWriter(f, chunk_size=30_000, compression='zstd', level=1, message_index=False)
        w.start('ros2', 'test')
        for s in summary.schemas.values():
            w.register_schema(s.name, s.encoding, s.data)
        for c in summary.channels.values():
            w.register_channel(c.topic, c.message_encoding, c.schema_id, c.metadata)
        for cid, t, data in msgs:
            w.add_messages([(cid, data)], t, None)
        w.finish()
    assert (dst / 'dst.mcap').stat().st_size < (src / 'src.mcap').stat().st_size - 16 * len(msgs)
    with open(dst / 'dst.mcap', 'rb') as f:
        mr = make_reader(f)
        assert not any(ci.message_index_offsets for ci in mr.get_summary().chunk_indexes)
        assert [(ch.id, m.log_time, bytes(m.data)) for _s, ch, m in mr.iter_messages()] == msgs
    assert len(list(stream.BagStream(dst).raw())) == len(msgs)
    with Reader(dst) as reader:
        assert reader.message_count == len(msgs)
        assert list(reader.messages()) == []


def test_the_writer_keeps_samples_with_their_tags_blanked(tmp_path):
    """BagWriter keeps a signed sample with the blank tag (the recorder checked the MAC on
    receipt): its other bytes as given, so the values are the published ones; another
    encoding of a sampled topic and the other topics' messages as given; ``keep_tags``
    keeps the signed bytes. Every reader reads the blanked samples."""
    key = node_io.run_key('3c' * 16)
    topics = {node_io.COMMAND: node_io.JOINT_STATE, node_io.CLOCK: node_io.CLOCK_TYPE}
    signed = [node_io.encode_at(node_io.COMMAND, k * 1_000_000, (0.5 * k, 1.0, 2.0, 3.0), key)
              for k in range(50)]
    other = signed[0][:-8] + b'\x00' * 8 + b'\x00' * 4       # not the fixed layout
    clock = bytes(range(12))
    expect = {'blank': [node_io.codec(node_io.COMMAND).unsigned(d) for d in signed],
              'keep': signed}
    for mode in ('blank', 'keep'):
        path = tmp_path / mode
        w = bag_writer.BagWriter(path, topics, keep_tags=mode == 'keep')
        for k, data in enumerate(signed):
            w.write_batch([(w.connections[node_io.COMMAND], data),
                           (w.connections[node_io.CLOCK], clock)], k * 1_000_000)
        w.write(w.connections[node_io.COMMAND], 60_000_000, other)
        w.close()
        got = [(t, d) for t, _m, _s, d in bagmod.iter_raw(path, reader='mcap')]
        assert [d for t, d in got if t == node_io.COMMAND] == expect[mode] + [other]
        assert [d for t, d in got if t == node_io.CLOCK] == [clock] * 50
        blank = [d[16:16 + node_io.TAG_LEN] == node_io.BLANK_TAG.encode()
                 for d in expect[mode]]
        assert all(blank) if mode == 'blank' else not any(blank)
        for d, s in zip(expect[mode], signed, strict=True):
            assert node_io.fixed_layout(node_io.COMMAND, d) == \
                node_io.fixed_layout(node_io.COMMAND, s)
        assert [d for t, _m, _s, d in bagmod.iter_raw(path, [node_io.COMMAND])] == \
            expect[mode] + [other]                                   # rosbags alike
