"""Bag reading and scoring on synthetic bags with known signals; bad bags exit 2."""

import csv
import io
import json
import math
import shutil
import sqlite3
import warnings

import pytest
import yaml
from conftest import eha
from synth import TIMING, make_bag

from eha_analysis import bag as bagmod
from eha_analysis import bag_writer, scoring


@pytest.fixture(scope='module')
def known(tmp_path_factory):
    path = tmp_path_factory.mktemp('bags') / 'known'
    info = make_bag(path)
    return path, info


def test_both_readers_decode_the_same_arrays(known):
    path, info = known
    a = bagmod.load_bag(path, reader='rosbags')
    b = bagmod.load_bag(path, reader='mcap')
    for data in (a, b):
        assert data.finalized and not data.missing and not data.warnings
        for topic, n in info['counts'].items():
            assert data.counts.get(topic, 0) == n
        assert data.metadata_counts == info['counts']
        assert data.series['/eha/state']['t'] == pytest.approx(info['t'], abs=1e-12)
        assert (data.series['/eha/state']['z'] == info['z']).all()
        assert data.diagnostics['plant: timing']['steps'] == 3000
    for topic in a.series:
        for key in a.series[topic]:
            assert (a.series[topic][key] == b.series[topic][key]).all(), (topic, key)


def test_score_hand_computed(known):
    path, _ = known
    s, _ = scoring.score_bag(path)
    tr = s['tracking']
    expect = {
        'full': (math.sqrt((1 + 4 + 9) / 3), 2.0, 3.0),
        'from_1s': (math.sqrt((4 + 9) / 2), 2.5, 3.0),
        'pre_fault': (math.sqrt((1 + 4) / 2), 1.5, 2.0),
        'post_fault': (3.0, 3.0, 3.0),
    }
    for window, (erms, ea, emax) in expect.items():
        assert tr[window]['erms'] == pytest.approx(erms, abs=1e-9)
        assert tr[window]['ea'] == pytest.approx(ea, abs=1e-9)
        assert tr[window]['emax'] == pytest.approx(emax, abs=1e-9)
    assert s['t_fault'] == pytest.approx(2.0)
    assert s['observer_rms']['sigma1'] == pytest.approx(0.5, abs=1e-9)
    assert s['observer_rms']['sigma2'] == pytest.approx(2.0, abs=1e-9)
    assert s['u_rms'] == pytest.approx(3.0)
    assert s['wa_norm_final'] == pytest.approx(7.5)
    assert s['wc_norm_final'] == pytest.approx(0.25)
    assert s['timing'] == TIMING
    assert (s['controller'], s['trajectory'], s['case'], s['mode']) == \
        ('proposed', 'vfs', 'case2', 'lockstep')


def test_score_cli_table_json_csv(tmp_path, known):
    path, _ = known
    other = tmp_path / 'dbc_vfs_case2_lockstep_x'
    make_bag(other, controller='dbc', scale=2.0, params=False)  # info from the name
    r = eha('score', path, other)
    assert r.returncode == 0, r.stderr
    lines = r.stdout.splitlines()
    header = next(line for line in lines if line.startswith('| trajectory |'))
    assert header.split('|')[3:5] == [' dbc ', ' proposed ']  # registry order
    row = next(line for line in lines if line.startswith('| vfs | eRMS'))
    cells = [c.strip() for c in row.split('|')[3:5]]
    assert float(cells[1]) == pytest.approx(math.sqrt(14 / 3), rel=1e-3)
    assert float(cells[0]) == pytest.approx(2 * math.sqrt(14 / 3), rel=1e-3)
    assert 'timing: latency_p99_us' in r.stdout
    j = eha('score', '--json', path, other)
    assert j.returncode == 0, j.stderr
    scores = json.loads(j.stdout)
    assert [s['controller'] for s in scores] == ['proposed', 'dbc']
    assert scores[1]['tracking']['post_fault']['emax'] == pytest.approx(6.0)
    c = eha('score', '--csv', path)
    assert c.returncode == 0, c.stderr
    rows = list(csv.DictReader(io.StringIO(c.stdout)))
    val = {r['quantity']: r['value'] for r in rows}
    assert float(val['ea full [mm]']) == pytest.approx(2.0)
    assert float(val['timing: speed_factor']) == 2.5


def _one_line_error(r, name):
    assert r.returncode == 2, (r.stdout, r.stderr)
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1, r.stderr
    assert str(name) in lines[0], lines[0]
    return lines[0]


def test_bad_bags_exit_2_naming_the_file(tmp_path, known):
    path, _ = known
    missing = tmp_path / 'nope'
    assert 'no such bag' in _one_line_error(eha('score', missing), missing)
    empty_dir = tmp_path / 'emptydir'
    empty_dir.mkdir()
    assert 'empty' in _one_line_error(eha('score', empty_dir), empty_dir)
    empty_file = tmp_path / 'empty.mcap'
    empty_file.write_bytes(b'')
    assert 'empty' in _one_line_error(eha('score', empty_file), empty_file)
    # truncated: half of a finalized bag's file, metadata.yaml says more
    trunc = tmp_path / 'trunc'
    shutil.copytree(path, trunc)
    f = trunc / 'known.mcap'
    f.write_bytes(f.read_bytes()[: f.stat().st_size // 2])
    assert 'truncated' in _one_line_error(eha('score', trunc), f)
    # truncated inside the header
    f2 = tmp_path / 'header.mcap'
    f2.write_bytes((path / 'known.mcap').read_bytes()[:12])
    assert 'truncated' in _one_line_error(eha('score', f2), f2)
    # foreign: a sqlite3 rosbag2, a non-MCAP file, a bag with none of our topics
    db = tmp_path / 'sqlite_bag'
    db.mkdir()
    sqlite3.connect(db / 'sqlite_bag_0.db3').close()
    (db / 'metadata.yaml').write_text(yaml.safe_dump({'rosbag2_bagfile_information': {
        'version': 8, 'storage_identifier': 'sqlite3',
        'relative_file_paths': ['sqlite_bag_0.db3']}}))
    assert 'foreign' in _one_line_error(eha('score', db), db)
    txt = tmp_path / 'notes.mcap'
    txt.write_text('hello, not a bag\n')
    assert 'not an MCAP' in _one_line_error(eha('score', txt), txt)
    alien = tmp_path / 'alien'
    make_bag(alien, n=50, skip_topics=('/eha/state', '/eha/reference', '/eha/plant/truth',
                                       '/eha/observer/sigma1', '/eha/observer/sigma2',
                                       '/eha/position_loop/desired_force',
                                       '/eha/force_loop/command', '/eha/monitor/alarm'))
    assert 'foreign' in _one_line_error(eha('score', alien), alien)


def test_partial_bag_scores_with_warning(tmp_path):
    path = tmp_path / 'partial'
    make_bag(path, n=1500, skip_topics=('/eha/observer/sigma2', '/eha/force_loop/command'))
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter('always')
        data = bagmod.load_bag(path)
    assert data.missing == ['/eha/observer/sigma2', '/eha/force_loop/command']
    assert any('partial bag' in str(w.message) and '/eha/observer/sigma2' in str(w.message)
               for w in caught)
    r = eha('score', path)
    assert r.returncode == 0, r.stderr
    assert 'warning' in r.stderr and 'missing topics: /eha/observer/sigma2, ' \
        '/eha/force_loop/command' in r.stderr
    assert '| eRMS full [mm] |' in r.stdout


def test_unfinalized_bag_reads_to_last_chunk(tmp_path, known):
    """A recording cut off mid-chunk (as by SIGKILL) reads up to its last whole chunk."""
    path, info = known
    cut = tmp_path / 'cut'
    shutil.copytree(path, cut)
    f = cut / 'known.mcap'
    data = f.read_bytes()
    end, footer, chunks = bagmod._scan_records(data)
    assert footer and chunks > 2
    # drop the summary and footer and half of the last chunk
    chunk_starts = []
    pos = 8
    while pos < len(data):
        op = data[pos]
        length = int.from_bytes(data[pos + 1:pos + 9], 'little')
        if op == 0x06:
            chunk_starts.append((pos, pos + 9 + length))
        if op == 0x02:
            break
        pos += 9 + length
    # cut inside a chunk before the last one: the chunk writer flushes on wall time, so the
    # last chunk may hold only the closing diagnostics; every earlier chunk holds samples
    cut_start, cut_end = chunk_starts[len(chunk_starts) // 2]
    assert cut_end < chunk_starts[-1][1]
    f.write_bytes(data[: cut_start + (cut_end - cut_start) // 2])
    meta = yaml.safe_load((cut / 'metadata.yaml').read_text())
    for t in meta['rosbag2_bagfile_information']['topics_with_message_count']:
        t['message_count'] = 0  # metadata.yaml as refreshed before the first flush
    (cut / 'metadata.yaml').write_text(yaml.safe_dump(meta))
    results = []
    for reader in ('rosbags', 'mcap'):
        with pytest.warns(bagmod.BagWarning, match='not finalized'):
            d = bagmod.load_bag(cut, reader=reader)
        n = d.counts['/eha/state']
        assert 0 < n < info['t'].size
        assert d.series['/eha/state']['t'] == pytest.approx(info['t'][:n], abs=1e-12)
        results.append(d.counts)
    assert results[0] == results[1]


def test_plots_are_written(tmp_path, known):
    path, _ = known
    other = tmp_path / 'bsmcdo_vfs_case2'
    make_bag(other, controller='bsmcdo', scale=1.5, params=False)
    out = tmp_path / 'figs'
    r = eha('score', '--plots', out, path, other)
    assert r.returncode == 0, r.stderr
    names = sorted(p.name for p in out.glob('*.png'))
    assert names == ['vfs_case2_error.png', 'vfs_case2_observers.png',
                     'vfs_case2_response.png', 'vfs_case2_weights.png']
    for p in out.glob('*.png'):
        assert p.read_bytes()[:8] == b'\x89PNG\r\n\x1a\n' and p.stat().st_size > 10_000


def test_signed_samples_decode_like_the_readers(tmp_path):
    """A bag of the nodes' own signed layout takes the direct decoder; its arrays are those
    the readers' own deserializers give."""
    import numpy as np

    from eha_common import topics as T
    path = tmp_path / 'signed'
    key = bytes(range(32))
    w = bag_writer.BagWriter(path, {tp: T.TOPIC_TYPES[tp] for tp in T.SAMPLED_TOPICS})
    for i in range(50):
        t = i * 1e-3
        w.write(w.connections[T.STATE], i + 1, T.encode_state(t, 0.01 * i, -0.5, 3.25e3, key))
        for tp in T.SAMPLED_TOPICS[1:]:
            values = [np.sin(i + j) * 10.0 ** j for j in range(len(T.FIELDS[tp]))]
            w.write(w.connections[tp], i + 1, T.encode_vector(tp, t, values, key))
    w.close()
    for reader in ('rosbags', 'mcap'):
        rows = {}
        for topic, _type, _stamp, raw, decode in bagmod._iter_messages(path, reader):
            assert T.fixed_layout(topic, raw) is not None
            rows.setdefault(topic, []).append(bagmod._sample_row(topic, decode(raw)))
        series = bagmod.load_bag(path, reader=reader).series
        assert series.keys() == rows.keys()
        for tp, r in rows.items():
            ref = np.asarray(r)
            for j, col in enumerate(('t',) + T.FIELDS[tp]):
                assert np.array_equal(series[tp][col], ref[:, j]), (reader, tp, col)


def test_plot_envelope_keeps_every_extreme_and_the_ends():
    """The figures draw the min/max envelope of long series (eha_analysis.plots.envelope)."""
    import numpy as np
    from eha_analysis.plots import ENVELOPE, envelope
    rng = np.random.default_rng(3)
    t = np.arange(30000) * 1e-3
    y = np.sin(t) + 0.01 * rng.standard_normal(t.size)
    y[12345] = 7.0                     # a one-sample spike
    y[20001] = -9.0
    te, ye = envelope(t, y)
    assert len(te) <= 2 * ENVELOPE + 2 and np.all(np.diff(te) > 0)
    assert te[0] == t[0] and te[-1] == t[-1]
    assert ye.max() == 7.0 and ye.min() == -9.0 and 12.345 in te
    edges = np.linspace(0, t.size, ENVELOPE + 1).astype(int)
    for a, b in zip(edges[:-1], edges[1:], strict=True):     # every slice's extremes kept
        inside = (te >= t[a]) & (te <= t[b - 1])
        assert ye[inside].max() == y[a:b].max() and ye[inside].min() == y[a:b].min()
    short_t, short_y = envelope(t[:100], y[:100])
    assert np.array_equal(short_y, y[:100])
