"""eha replay republishes the recorded raw messages, in order, with their timing."""

import json
import sys
import time

from conftest import HERE, eha
from synth import make_bag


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
