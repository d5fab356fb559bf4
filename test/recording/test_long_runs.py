"""Long runs in bounded memory (issue 24): the paired (twin) scores streamed against the
in-memory ones, the exact percentile and moving RMS of eha_analysis.paired_stream.PairedStream, and
the memory of the twin pairing and of replay's message stream not growing with the run."""

import json
import math
import tracemalloc
import warnings

import numpy as np
import pytest
from conftest import eha
from synth import make_bag

from eha_analysis import bag as bagmod
from eha_analysis import paired, paired_stream, scoring, stream, streamed

#: the keys of paired_scores summed over the window (Neumaier over pieces: 1e-12)
SUMS = ('degradation', 'erms_post', 'erms_twin_post')


def assert_same_paired(got, ref):
    assert got.keys() == ref.keys()
    for k, y in ref.items():
        x = got[k]
        if isinstance(y, float) and math.isnan(y):
            assert isinstance(x, float) and math.isnan(x), k
        elif k in SUMS and isinstance(y, float) and math.isfinite(y):
            assert x == pytest.approx(y, rel=1e-12, abs=0), k
        else:
            assert x == y, k


def _feed(ps, t, e, et, rng):
    i = 0
    while i < t.size:
        j = i + int(rng.integers(1, 500))
        ps.add(t[i:j], e[i:j], et[i:j])
        i = j


def test_percentile_ranks_are_numpys():
    rng = np.random.default_rng(4)
    for n in (1, 2, 3, 20, 21, 101, 4099, 65537):
        x = rng.standard_normal(n) ** 2
        lo, hi, g = paired_stream._percentile_ranks(n)
        s = np.sort(x)
        assert paired_stream._lerp(s[lo], s[hi], g) == float(np.percentile(x, paired.QUANTILE)), n


def test_kth_by_histogram_passes():
    rng = np.random.default_rng(5)
    sp = paired_stream._Spill(1)
    x = np.concatenate((rng.random(3000) * 1e-4, np.full(500, 2.5e-5), [0.0, np.inf]))
    rng.shuffle(x)
    for i in range(0, x.size, 777):
        sp.add(x[i:i + 777])
    s = np.sort(x)
    for k in (0, 1, 500, 1750, 2999, x.size - 2, x.size - 1):
        assert paired_stream._kth(sp, 0, k, 64) == s[k], k
    sp.close()


@pytest.mark.parametrize('piece', [5, 97, 1000])
def test_paired_stream_equals_paired_scores(piece):
    """In pieces (piece < the run): moving RMS, percentile, recovery, peak and times
    exactly; the window's RMS values to 1e-12 (summed per piece)."""
    rng = np.random.default_rng(piece)
    recovered = 0
    for trial in range(12):
        n = int(rng.integers(1500, 4000))
        t = np.arange(n) * 1e-3
        et = 1e-4 * rng.standard_normal(n) * (trial % 5 != 0)        # some twins exact 0
        e = et + np.where(t >= 0.5, 3e-3 * np.exp(-(t - 0.5) * (5 + 10 * rng.random())), 0)
        if trial % 4 == 1:
            e[n // 2] = np.nan                                       # a diverged sample
        t0 = 0.5 if trial % 3 else float(rng.uniform(0.0, t[-1] + 0.1))
        ref = paired.paired_scores(t, e, et, t0)
        recovered += ref['recovered']
        ps = paired_stream.PairedStream(piece)
        _feed(ps, t, e, et, rng)
        assert_same_paired(ps.result(t0), ref)
    assert 0 < recovered < 12                    # both outcomes were compared


def test_paired_stream_short_is_paired_scores_itself():
    rng = np.random.default_rng(1)
    t = np.arange(3000) * 1e-3
    et = 1e-4 * rng.standard_normal(t.size)
    e = et + (t >= 1.0) * 2e-3
    ps = paired_stream.PairedStream()
    _feed(ps, t, e, et, rng)
    assert ps.result(1.0) == paired.paired_scores(t, e, et, 1.0)


def test_paired_stream_bad_input():
    ps = paired_stream.PairedStream(10)
    with pytest.raises(ValueError, match='must be finite'):
        ps.add(np.arange(3.0), np.zeros(3), np.array([0.0, np.nan, 0.0]))
    with pytest.raises(ValueError, match='one length'):
        ps.add(np.arange(3.0), np.zeros(2), np.zeros(3))
    assert ps.n == 0
    ps.close()


def _twin_error(t):
    return np.where(t < 1.0 - 1e-9, 1e-3, 2e-3)


def _recovering(t):
    return np.where(t < 2.0 - 1e-9, 1e-3, 1e-3 + 4e-3 * np.exp(-(t - 2.0) * 8.0))


def _quiet(fn, *args, **kwargs):
    with warnings.catch_warnings():
        warnings.simplefilter('ignore', bagmod.BagWarning)
        return fn(*args, **kwargs)


@pytest.mark.parametrize('shape', ['default', 'recovering', 'signed_gap'])
def test_twin_streamed_equals_in_memory(tmp_path, shape, monkeypatch):
    """streamed.paired_from_bags (both bags streamed) against eha score --twin's in-memory
    pairing, whole (bit for bit) and in pieces of a few hundred samples (1e-12)."""
    from eha_bringup.commands import score as score_cmd
    kw = {'default': {}, 'recovering': {'error': _recovering, 'n': 6000},
          'signed_gap': {'signed': True, 'drop': range(900, 1000), 'chunk_size': 30_000}}[shape]
    run, twin = tmp_path / 'run', tmp_path / 'twin'
    make_bag(run, **kw)
    make_bag(twin, t_fault=None, error=_twin_error, n=kw.get('n', 3000),
             signed=kw.get('signed', False))
    s_mem, data = _quiet(scoring.score_bag, run, reader='memory')
    _s, twin_data = _quiet(scoring.score_bag, twin, reader='memory')
    score_cmd.pair_with_twin(s_mem, data, twin_data)
    ref = s_mem['faults']['paired']
    assert ref is not None
    got = _quiet(streamed.paired_from_bags, run, twin, s_mem['faults']['t_fault'])
    assert got == ref
    monkeypatch.setattr(stream, 'GROUP', 1)
    monkeypatch.setattr(paired_stream, 'IN_MEMORY', 300)
    got = _quiet(streamed.paired_from_bags, run, twin, s_mem['faults']['t_fault'])
    assert_same_paired(got, ref)


def test_score_twin_streams_and_says_the_same(tmp_path):
    run, twin = tmp_path / 'dbc_vfs_case2', tmp_path / 'dbc_vfs_case2_twin'
    make_bag(run, error=_recovering, n=5000)
    make_bag(twin, t_fault=None, error=_twin_error, n=5000)
    a = eha('score', run, '--twin', twin, '--json')
    b = eha('score', run, '--twin', twin, '--json', '--reader', 'memory')
    assert a.returncode == 0 and b.returncode == 0, a.stderr + b.stderr
    pa, pb = (json.loads(r.stdout)[0]['faults']['paired'] for r in (a, b))
    assert pa == pb and pa['recovered']
    bad = eha('score', run, '--twin', tmp_path / 'nothing')
    assert bad.returncode != 0 and len(bad.stderr.strip().splitlines()) == 1


def _peak(fn):
    tracemalloc.start()
    try:
        fn()
        return tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()


def test_memory_of_twin_pairing_and_replay_does_not_grow(tmp_path, monkeypatch):
    """The largest allocation of the streamed twin pairing and of replay's message stream
    is set by the pieces (here made small), not by the run: 4x the run, < 1.3x the peak."""
    from eha_bringup.replay import Messages
    monkeypatch.setattr(stream, 'GROUP', 200_000)
    monkeypatch.setattr(paired_stream, 'IN_MEMORY', 2000)
    pair, play = [], []
    for n in (4000, 16000):
        run, twin = tmp_path / f'run{n}', tmp_path / f'twin{n}'
        make_bag(run, n=n, signed=True, chunk_size=100_000, t_fault=1.5)
        make_bag(twin, n=n, signed=True, chunk_size=100_000, t_fault=None, error=_twin_error)
        pair.append(_peak(lambda r=run, w=twin: _quiet(streamed.paired_from_bags, r, w, 1.5)))
        msgs = Messages(run)
        play.append(_peak(lambda m=msgs: sum(1 for _ in m)))
    assert pair[1] < 1.3 * pair[0], pair
    assert play[1] < 1.3 * play[0], play
