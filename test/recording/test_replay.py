"""eha replay republishes the recorded raw messages, in order, with their timing."""

import json
import os
import sys
import time

from conftest import HERE, eha
from synth import make_bag

from eha_analysis import bag as bagmod
from eha_common import topics as node_io


def test_replay_delivers_every_message_in_order(tmp_path, procs):
    n = 1500
    path = tmp_path / 'bag'
    make_bag(path, n=n)
    sub = procs.start([sys.executable, str(HERE / 'synthetic_subscriber.py'), '/eha/state',
                       str(n), '60'])
    assert sub.stdout.readline().strip() == 'ready'
    t0 = time.monotonic()
    r = eha('replay', path, '--rate', '2', '--topics', '/eha/state', '/eha/reference',
            '--clock', '--wait-subscribers', '20', timeout=120)
    elapsed = time.monotonic() - t0
    assert r.returncode == 0, r.stderr
    assert f'published {2 * n} messages on 2 topics' in r.stderr
    out, _ = sub.communicate(timeout=60)
    stamps = json.loads(out.strip().splitlines()[-1])
    assert stamps == [k * 1_000_000 for k in range(n)]
    # recorded span 1.499 s at rate 2: at least ~0.75 s of playback
    assert elapsed > 0.7


def test_replay_signs_the_blank_tags_with_the_feeding_runs_key(tmp_path, procs):
    """A bag keeps blank tags (the recorder checked them on receipt); `eha replay` with
    EHA_RUN_KEY signs every sample again, so a node holding that key accepts all of them
    (stamps and values as recorded); without the key the same node refuses every one."""
    n = 300
    key = '5a' * 16
    path = tmp_path / 'bag'
    make_bag(path, n=n, signed=True)          # the nodes' layout, blank tags: as recorded
    raw = [d for t, _m, _s, d in bagmod.iter_raw(path, [node_io.STATE], reader='mcap')]
    assert raw and all(node_io.codec(node_io.STATE).unsigned(d) == d for d in raw)
    base = {k: v for k, v in os.environ.items() if k != node_io.KEY_ENV}
    for env_key, accepted, refused in (({node_io.KEY_ENV: key}, n, 0), ({}, 0, n)):
        sub = procs.start([sys.executable, str(HERE / 'synthetic_subscriber.py'),
                           node_io.STATE, str(n), '60', key])
        assert sub.stdout.readline().strip() == 'ready'
        r = eha('replay', path, '--rate', '20', '--topics', node_io.STATE,
                '--wait-subscribers', '20', timeout=120, env={**base, **env_key})
        assert r.returncode == 0, r.stderr
        out, _ = sub.communicate(timeout=60)
        got = json.loads(out.strip().splitlines()[-1])
        assert (len(got['stamps']), got['refused']) == (accepted, refused)
        if accepted:
            assert got['stamps'] == [k * 1_000_000 for k in range(n)]
    r = eha('replay', path, env={**base, node_io.KEY_ENV: 'xyz'})
    assert r.returncode == 2 and 'hexadecimal' in r.stderr


def test_replay_bad_input(tmp_path):
    r = eha('replay', tmp_path / 'missing')
    assert r.returncode == 2 and len(r.stderr.strip().splitlines()) == 1
    assert 'missing' in r.stderr
    path = tmp_path / 'bag'
    make_bag(path, n=10)
    r = eha('replay', path, '--rate', '0')
    assert r.returncode == 2 and '--rate' in r.stderr
    r = eha('replay', path, '--topics', '/nope')
    assert r.returncode == 2 and 'no messages on /nope' in r.stderr
