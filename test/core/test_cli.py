import json
import os
import subprocess
import sys

import pytest


def _sim(*args):
    return subprocess.run([sys.executable, '-m', 'eha_bringup.cli', 'sim', *args],
                          capture_output=True, text=True, env=os.environ.copy(), timeout=120)


@pytest.mark.parametrize('args', [
    ('--duration', '-1'),
    ('--duration', 'nan'),
    ('--set', 'k3=inf'),
    ('--set', 'bogus=1'),
    ('--controller', 'pid'),
    ('--case', 'case9'),
])
def test_bad_input_exits_2_with_one_line(args):
    p = _sim(*args)
    assert p.returncode == 2
    assert 'Traceback' not in p.stderr
    assert len(p.stderr.strip().splitlines()) == 1


def test_json_output():
    p = _sim('--controller', 'dbc', '--trajectory', 'ramp', '--duration', '0.5', '--json')
    assert p.returncode == 0, p.stderr
    out = json.loads(p.stdout)
    assert out['metrics']['full']['erms'] > 0
