"""ros2run's rule for every executable of the block table (plus the recorder, the composed
system and the eha tool) and the committed parameter files."""

import os
import subprocess
import sys
from pathlib import Path

import pytest
from ament_index_python.packages import get_package_prefix

from eha_bringup import system
from eha_common import blocks

ROOT = Path(__file__).resolve().parents[2]
#: every executable a user can `ros2 run`: each block's, the recorder's, the composed system
EXECUTABLES = [(b.package, b.executable) for b in (*blocks.BLOCKS, blocks.RECORDER)] + \
    [('eha_bringup', 'eha_system')]


def _path(package, exe):
    return Path(get_package_prefix(package)) / 'lib' / package / exe


def test_eha_tool_resolves_and_starts():
    exe = _path('eha_bringup', 'eha')
    assert exe.is_file() and os.access(exe, os.X_OK)
    res = subprocess.run([str(exe), '--help'], capture_output=True, text=True, timeout=60)
    assert res.returncode == 0, res.stderr
    for sub in ('sim', 'run', 'score', 'replay', 'compare'):
        assert sub in res.stdout


@pytest.mark.parametrize('package,exe', EXECUTABLES)
def test_node_executable_resolves_starts_and_rejects_bad_parameters(package, exe):
    """`ros2 run <pkg> <exe>` runs <prefix>/lib/<pkg>/<exe>: it must start, declare its
    parameters and refuse a bad one with exit code 2 and a message naming it."""
    path = _path(package, exe)
    assert path.is_file() and os.access(path, os.X_OK), path
    bad = f'bag_path:={ROOT}' if exe == 'recorder_node' else 'control_period:=-1.0'
    res = subprocess.run([str(path), '--ros-args', '-p', bad], capture_output=True, text=True,
                         timeout=60, env={**os.environ, 'ROS_DOMAIN_ID': '231'})
    out = res.stdout + res.stderr
    assert res.returncode == 2, out
    assert ('control_period' in out) or (str(ROOT) in out), out
    assert 'Traceback' not in out


def test_the_table_names_distinct_executables_and_nodes():
    names = [b.name for b in (*blocks.BLOCKS, blocks.RECORDER)]
    exes = [(b.package, b.executable) for b in (*blocks.BLOCKS, blocks.RECORDER)]
    assert len(set(names)) == len(names) and len(set(exes)) == len(exes)
    assert blocks.PLANT in blocks.BLOCKS and blocks.PLANT not in blocks.DOWNSTREAM


#: (executable's block, parameter) pairs a node must refuse at start: an unknown controller,
#: and a non-finite value of a gain on the one node that owns (declares) it
REFUSED = [('force_loop', 'controller:=nope', 'controller'),
           ('position_loop', 'controller:=nope', 'controller'),
           ('position_loop', 'gains.k1:=nan', 'k1'),
           ('force_loop', 'gains.k3:=nan', 'k3'),
           ('mismatched_observer', 'gains.kappa1:=nan', 'kappa1'),
           ('matched_observer', 'gains.kappa2:=nan', 'kappa2')]


@pytest.mark.parametrize('name,arg,word', REFUSED)
def test_unknown_controller_and_non_finite_gain_refused_at_start(name, arg, word):
    b = blocks.block(name)
    res = subprocess.run([str(_path(b.package, b.executable)), '--ros-args', '-p', arg],
                         capture_output=True, text=True, timeout=60,
                         env={**os.environ, 'ROS_DOMAIN_ID': '231'})
    assert res.returncode == 2, res.stdout + res.stderr
    assert word in res.stderr, res.stderr
    assert 'Traceback' not in res.stdout + res.stderr


def test_each_gain_is_declared_only_by_its_owner():
    """A gain is a parameter of exactly one block (the one whose core uses it)."""
    from eha_controller.gain_params import OWNER
    declared = {b.name: {s.name for s in b.param_specs()} for b in blocks.BLOCKS}
    for gain, owner in OWNER.items():
        holders = [n for n, rows in declared.items() if f'gains.{gain}' in rows]
        assert holders == [owner], (gain, holders)
    assert {'gains.kappa1'} == {r for r in declared['mismatched_observer']
                                if r.startswith('gains.')}
    assert {'gains.kappa2'} == {r for r in declared['matched_observer']
                                if r.startswith('gains.')}
    assert not any(r.startswith('gains.') for r in declared['plant'])


def test_committed_parameter_files_match_the_core():
    cfg = ROOT / 'src/eha_bringup/config'
    for name, text in system.all_files().items():
        assert (cfg / name).read_text() == text, \
            f'{name} is stale: run python -m eha_bringup.system --write'


def test_colcon_identifies_the_ament_python_packages():
    res = subprocess.run([sys.executable, '-m', 'colcon', 'list', '--base-paths', 'src'],
                         cwd=ROOT, capture_output=True, text=True, timeout=120)
    if res.returncode != 0:  # colcon has no __main__ in some versions: use the script
        res = subprocess.run([str(Path(sys.executable).parent / 'colcon'), 'list',
                              '--base-paths', 'src'], cwd=ROOT, capture_output=True,
                             text=True, timeout=120)
    lines = sorted(line.split() for line in res.stdout.strip().splitlines())
    assert [(n, t) for n, _, t in lines] == [
        ('eha_analysis', '(ros.ament_python)'),
        ('eha_bringup', '(ros.ament_python)'), ('eha_common', '(ros.ament_python)'),
        ('eha_controller', '(ros.ament_python)'),
        ('eha_observers', '(ros.ament_python)'), ('eha_plant', '(ros.ament_python)')]
