"""ros2run's rule for every executable, the launch file and the committed parameter files."""

import ast
import os
import subprocess
import sys
from pathlib import Path

import pytest
from ament_index_python.packages import get_package_prefix

from eha_bringup import system

ROOT = Path(__file__).resolve().parents[2]
EXECUTABLES = [(s.package, s.executable) for s in (*system.NODES, system.RECORDER)]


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


@pytest.mark.parametrize('value', ['nope', 'nan'])
def test_unknown_controller_and_non_finite_gain_refused_at_start(value):
    path = _path('eha_controller', 'force_loop_node')
    arg = f'controller:={value}' if value == 'nope' else f'gains.k1:={value}'
    res = subprocess.run([str(path), '--ros-args', '-p', arg], capture_output=True, text=True,
                         timeout=60, env={**os.environ, 'ROS_DOMAIN_ID': '231'})
    assert res.returncode == 2, res.stdout + res.stderr
    assert ('controller' in res.stderr) or ('k1' in res.stderr), res.stderr


def test_launch_file_names_every_node_and_parameter_file():
    src = (ROOT / 'src/eha_bringup/launch/eha.launch.py').read_text()
    tree = ast.parse(src)
    consts = {n.value for n in ast.walk(tree) if isinstance(n, ast.Constant)}
    for spec in (*system.NODES, system.RECORDER):
        assert {spec.package, spec.executable, spec.name} <= consts, spec
    for f in system.COMMON_FILES:
        assert f in consts, f
    assert "f'scenario_{trajectory}_{case}.yaml'" in src
    assert system.scenario_file('{trajectory}', '{case}') == 'scenario_{trajectory}_{case}.yaml'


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
