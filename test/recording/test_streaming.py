"""Streaming scores (eha_analysis.scoring.score_stream, eha_analysis.stream) against the
in-memory scores (eha_analysis.bag.load_bag + scoring.score_data) on every bag shape the
recording tests use: equal, sums to 1e-12 relative (running sums add the chunks' sums in
another order than numpy's pairwise sum of the whole array), everything else exactly."""

import json
import math
import shutil
import subprocess
import sys
import warnings

import numpy as np
import pytest
from synth import make_bag

from eha_analysis import bag as bagmod
from eha_analysis import bag_writer, mcap_records, runs, scoring, series, stream
from eha_common import topics as T


def _flat(d, prefix=''):
    if isinstance(d, dict):
        for k, v in d.items():
            yield from _flat(v, f'{prefix}.{k}')
    elif isinstance(d, list):
        yield prefix, tuple(d)
    else:
        yield prefix, d


def assert_same_scores(new, old):
    a, b = dict(_flat(new)), dict(_flat(old))
    assert a.keys() == b.keys()
    for k in a:
        x, y = a[k], b[k]
        if isinstance(x, float) and isinstance(y, float):
            if math.isnan(y):
                assert math.isnan(x), k
            else:
                assert x == pytest.approx(y, rel=1e-12, abs=0), k
        else:
            assert x == y, k


def in_memory(path):
    with warnings.catch_warnings():
        warnings.simplefilter('ignore', bagmod.BagWarning)
        return scoring.score_data(bagmod.load_bag(path))


def streamed(path, **kwargs):
    with warnings.catch_warnings():
        warnings.simplefilter('ignore', bagmod.BagWarning)
        return scoring.score_stream(path, **kwargs)


def _fault_at_onset(t):
    return np.where(t < 2.0 - 1e-9, 1e-4 * np.sin(t), 3e-3 * np.exp(-(t - 2.0) * 3.0))


SHAPES = {
    'default': {},
    'signed': {'signed': True},
    'signed_small_chunks': {'signed': True, 'chunk_size': 20_000},
    'small_chunks': {'chunk_size': 20_000, 'error': _fault_at_onset},
    'tiny_chunks': {'chunk_size': 3_000, 'error': _fault_at_onset, 'signed': True,
                    't_fault': 2.5},
    'recovering': {'signed': True, 'error': _fault_at_onset, 'chunk_size': 50_000},
    'no_fault': {'t_fault': None},
    'fault_at_0': {'t_fault': 0.0},
    'fault_late': {'t_fault': 2.9},
    'partial': {'n': 1500, 'skip_topics': ('/eha/observer/sigma2', '/eha/force_loop/command')},
    'no_truth': {'skip_topics': (T.TRUTH,)},
    'no_alarm': {'skip_topics': (T.ALARM,)},
    'no_alarm_no_fault': {'skip_topics': (T.ALARM,), 't_fault': None},
    'no_reference': {'skip_topics': (T.REFERENCE,)},
    'gap': {'drop': range(1200, 1400)},
    'gap_signed': {'drop': range(1200, 1400), 'signed': True, 'chunk_size': 30_000},
    'short': {'n': 40, 't_fault': 0.02},
    'scaled': {'scale': 1e-3, 'n': 2500},
    'no_diagnostics_no_clock': {'diagnostics': False, 'clock': False},
}


#: shapes also streamed through the rosbags and mcap readers (slower)
READERS = ('default', 'signed_small_chunks', 'partial', 'gap')


@pytest.mark.parametrize('shape', sorted(SHAPES))
def test_streamed_scores_equal_the_in_memory_scores(tmp_path, shape):
    path = tmp_path / shape
    make_bag(path, **SHAPES[shape])
    new, run = streamed(path)
    assert isinstance(run, runs.StreamedRun)
    old = in_memory(path)
    assert_same_scores(new, old)
    # read in many small groups of chunks (a long run's case: the onset, the windows and
    # the joins fall across pieces)
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(stream, 'GROUP', 1)
        assert_same_scores(streamed(path)[0], old)
    # the readers' own deserializers, streamed in batches, give the same
    for reader in (('rosbags', 'mcap') if shape in READERS else ()):
        other, _ = streamed(path, reader=reader)
        assert_same_scores(other, new)


def test_streamed_unfinalized_bag(tmp_path):
    """A recording cut in the middle of a chunk (SIGKILL): up to the last whole chunk."""
    path = tmp_path / 'b'
    make_bag(path, signed=True, chunk_size=40_000)
    f = path / 'b.mcap'
    data = f.read_bytes()
    f.write_bytes(data[:len(data) * 2 // 3])
    meta = path / 'metadata.yaml'          # as refreshed at the last flush: <= the file
    meta.write_text(meta.read_text().replace('message_count: 3000', 'message_count: 1000')
                    .replace('message_count: 1\n', 'message_count: 0\n'))
    new, run = streamed(path)
    assert not run.finalized
    old = in_memory(path)
    assert 0 < old['samples'] < 3000
    assert_same_scores(new, old)


def test_streamed_bad_bags_raise_the_same_errors(tmp_path):
    path = tmp_path / 'meta'
    make_bag(path, n=300)
    meta = path / 'metadata.yaml'
    meta.write_text(meta.read_text().replace('message_count: 300', 'message_count: 301', 1))
    for fn in (in_memory, streamed):
        with pytest.raises(bagmod.BagError, match='truncated'):
            fn(path)
    empty = tmp_path / 'empty'
    w = bag_writer.BagWriter(empty, T.TOPIC_TYPES)
    w.close()
    for fn in (in_memory, streamed):
        with pytest.raises(bagmod.BagError, match='empty bag'):
            fn(empty)


def test_unsorted_stamps_fall_back_to_the_in_memory_path(tmp_path):
    """Samples whose stamps go back are not streamed: score_bag scores them in memory."""
    path = tmp_path / 'back'
    w = bag_writer.BagWriter(path, {tp: T.TOPIC_TYPES[tp] for tp in T.SAMPLED_TOPICS})
    for i, k in enumerate([0, 1, 3, 2, 4, 5]):
        t = k * 1e-3
        w.write(w.connections[T.STATE], i + 1, T.encode_state(t, 0.001 * k, 0.0, 0.0))
        w.write(w.connections[T.REFERENCE], i + 1, T.encode_vector(T.REFERENCE, t,
                                                                      [0.0, 0, 0, 0]))
    w.close()
    with pytest.raises(stream.NotStreamable):
        streamed(path)
    score, data = scoring.score_bag(path)
    assert isinstance(data, bagmod.BagData)
    assert_same_scores(score, in_memory(path))


def test_stream_join_matches_intersect():
    rng = np.random.default_rng(1)
    a = np.sort(rng.choice(5000, 3000, replace=False)) * 1e-3
    b = np.sort(rng.choice(5000, 3500, replace=False)) * 1e-3
    j = series.StreamJoin(2)
    got_a, got_b = [], []
    ia = ib = 0
    while ia < a.size or ib < b.size:
        na, nb = rng.integers(0, 300, 2)
        if ia < a.size:
            j.add(0, a[ia:ia + na], {'v': a[ia:ia + na]})
        if ib < b.size:
            j.add(1, b[ib:ib + nb], {'v': -b[ib:ib + nb]})
        ia, ib = ia + na, ib + nb
        _k, out = j.pop()
        if out is not None:
            got_a.append(out[0]['v'])
            got_b.append(out[1]['v'])
    ia_ref, (vb,) = series.join({'t': a}, {'t': b, 'v': -b}, 'v')
    assert np.array_equal(np.concatenate(got_a), a[ia_ref])
    assert np.array_equal(np.concatenate(got_b), vb)


def test_envelope_streamed_keeps_every_extreme_in_fixed_memory():
    from eha_analysis.plots import envelope
    t = np.arange(200_000) * 1e-3
    y = np.sin(t) + 1e-3 * np.random.default_rng(2).standard_normal(t.size)
    y[123_457] = 5.0
    y[77_777] = -5.0
    env = series.Envelope()
    for i in range(0, t.size, 7919):
        env.add(t[i:i + 7919], y[i:i + 7919])
    et, ey = env.curve()
    assert et.size <= 4 * env.pairs + 4 and np.all(np.diff(et) >= 0)
    assert ey.max() == 5.0 and ey.min() == -5.0
    assert (et[0], et[-1]) == (t[0], t[-1])
    short = series.Envelope()
    short.add(t[:3000], y[:3000])
    assert all(np.array_equal(u, v) for u, v in zip(short.curve(), envelope(t[:3000], y[:3000]),
                                                    strict=True))


#: measures the streamed scorer's traced peak of each bag given, in a fresh interpreter (what
#: earlier tests left in this one, caches and garbage, cannot enter the figure)
PEAK_PROBE = r'''
import gc, json, sys, tracemalloc, warnings
from eha_analysis import bag as bagmod
from eha_analysis import scoring, stream
stream.GROUP = int(sys.argv[1])
peaks = []
for path in sys.argv[2:]:
    with warnings.catch_warnings():
        warnings.simplefilter('ignore', bagmod.BagWarning)
        scoring.score_stream(path)      # warm: lazy imports and caches are not the run's
        gc.collect()
        tracemalloc.start()
        scoring.score_stream(path)
        peaks.append(tracemalloc.get_traced_memory()[1])
        tracemalloc.stop()
print(json.dumps(peaks))
'''


def test_memory_of_a_streamed_score_does_not_grow_with_the_run(tmp_path):
    """The streamed scorer's largest allocation is set by the chunks read at once
    (stream.GROUP, here made small so that both bags span many groups: 4000 samples are
    already past the size where the peak stops growing, 1.51 MB against 1.61 MB at 16000 and
    64000), not by the run."""
    paths = []
    for n in (4000, 16000):
        path = tmp_path / f'n{n}'
        make_bag(path, n=n, signed=True, chunk_size=25_000, t_fault=1.5)
        paths.append(str(path))
    out = subprocess.run([sys.executable, '-c', PEAK_PROBE, '50000', *paths],
                         capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr
    peaks = json.loads(out.stdout.strip().splitlines()[-1])
    assert peaks[1] < 1.3 * peaks[0], peaks


def test_open_bag_reads_only_the_ends(tmp_path, monkeypatch):
    path = tmp_path / 'b'
    make_bag(path, n=500)
    calls = []
    real = bagmod.Path.read_bytes
    monkeypatch.setattr(bagmod.Path, 'read_bytes', lambda self: calls.append(self) or
                        real(self))
    bag = bagmod.open_bag(path)
    assert bag.finalized and not calls
    shutil.rmtree(path)


def test_zstd_chunks_stream_like_the_readers(tmp_path):
    """A ros2-profile MCAP file with zstd-compressed chunks (the mcap package's writer, as
    rosbag2's zstd compression writes them) streams to the in-memory scores."""
    pytest.importorskip('zstandard')
    from mcap.writer import CompressionType, Writer
    store = bagmod.typestore()
    path = tmp_path / 'z.mcap'
    with open(path, 'wb') as f:
        w = Writer(f, chunk_size=50_000, compression=CompressionType.ZSTD)
        w.start(profile='ros2', library='test')
        text, _ = store.generate_msgdef(T.JOINT_STATE, ros_version=2)
        sid = w.register_schema(name=T.JOINT_STATE, encoding='ros2msg', data=text.encode())
        cids = {tp: w.register_channel(topic=tp, message_encoding='cdr', schema_id=sid)
                for tp in T.SAMPLED_TOPICS}
        pad = [0.0] * (len(T.FIELDS[T.TRUTH]) - 6)
        for k in range(3000):
            t = k * 1e-3
            e = 1e-3 if t < 1.5 else -2e-3
            z_d = 0.01 * np.sin(t)
            ns = k * 1_000_000 + 10**9
            w.add_message(cids[T.STATE], ns, T.encode_state(t, z_d + e, 0.0, 0.0), ns, k)
            w.add_message(cids[T.REFERENCE], ns, T.encode_vector(T.REFERENCE, t,
                                                                [z_d, 0, 0, 0]), ns, k)
            active = float(t >= 1.5)
            w.add_message(cids[T.TRUTH], ns, T.encode_vector(
                T.TRUTH, t, [0.0, 0.0, 0.0, 0.0, active, z_d + e] + pad), ns, k)
            for tp in T.SAMPLED_TOPICS[3:]:
                w.add_message(cids[tp], ns, T.encode_vector(
                    tp, t, [np.cos(k + j) for j in range(len(T.FIELDS[tp]))]), ns, k)
        w.finish()
    assert path.read_bytes().count(b'zstd') > 3                # compressed chunks
    new, _run = streamed(path)
    assert new['samples'] == 3000 and new['t_fault'] == pytest.approx(1.5)
    assert_same_scores(new, in_memory(path))


def test_diagnostics_reader_equals_rosbags():
    """mcap_records.diagnostic_statuses reads what rosbags' deserializer reads (names, keys,
    values, in order), and declines (None) what it is not sure of."""
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
    from rclpy.serialization import serialize_message
    arr = DiagnosticArray()
    arr.header.frame_id = 'frame'
    arr.header.stamp.sec = 12
    arr.status = [DiagnosticStatus(level=b'\x01', name='plant: timing', message='',
                                   hardware_id='eha',
                                   values=[KeyValue(key='steps', value='3000'),
                                           KeyValue(key='mode', value='lockstep'),
                                           KeyValue(key='', value='µs ok')]),
                  DiagnosticStatus(name='recorder', message='x' * 7, values=[])]
    raw = serialize_message(arr)
    got = mcap_records.diagnostic_statuses(raw)
    msg = bagmod._rosbags_deserialize(bagmod.typestore(), T.DIAGNOSTIC_ARRAY, raw)
    assert got == [(s.name, [(kv.key, kv.value) for kv in s.values]) for s in msg.status]
    assert mcap_records.diagnostic_statuses(raw[:-9]) is None
    assert mcap_records.diagnostic_statuses(b'\x01\x00' + raw[2:]) is None      # big-endian
    assert mcap_records.diagnostic_statuses(raw + bytes(8)) is None
