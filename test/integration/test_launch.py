"""The launch file is derived from the block table: what it starts is the plain data of
``eha_bringup.layouts.node_actions_data`` (checked here for both layouts, with and without
a recorder), and, where ``launch`` is installed, the entities of generate_launch_description.
"""

import ast
import importlib.util
import os
import time
from pathlib import Path

import pytest
import yaml

from eha_bringup import layouts, system
from eha_common import blocks, registry

ROOT = Path(__file__).resolve().parents[2]
LAUNCH_FILE = ROOT / 'src/eha_bringup/launch/eha.launch.py'


def _data(tmp_path, layout, record, bag_path='', mode='lockstep', controller='proposed',
          duration=None, sub='o'):
    out = tmp_path / sub
    out.mkdir(parents=True, exist_ok=True)
    return layouts.node_actions_data(controller, 'vfs', 'case2', mode, layout, record,
                                     bag_path, duration, overrides_dir=str(out))


def _overrides(entry):
    path = entry['parameters'][-1]
    assert path.endswith('overrides.yaml'), entry['parameters']
    return yaml.safe_load(Path(path).read_text())


def _section(over, name):
    return over.get(name, {}).get('ros__parameters', {})


def _flat(d, prefix=''):
    out = {}
    for k, v in d.items():
        if isinstance(v, dict):
            out.update(_flat(v, f'{prefix}{k}.'))
        else:
            out[f'{prefix}{k}'] = v
    return out


def _check_common(entries, record, mode='lockstep'):
    cfg = system.config_dir()
    files = [str(Path(cfg) / f) for f in system.COMMON_FILES] + \
        [str(Path(cfg) / system.scenario_file('vfs', 'case2'))]
    over = _overrides(entries[0])
    for e in entries:
        assert set(e) >= {'package', 'executable', 'name', 'parameters', 'arguments'}, e
        assert [str(p) for p in e['parameters'][:-1]] == files
        assert all(Path(p).is_file() for p in e['parameters'])
        assert _overrides(e) == over            # one overrides file for every process
    every = _flat(_section(over, '/**'))
    assert every['mode'] == mode and every['controller'] == 'proposed'
    assert every['startup.extra_subscribers'] == (1 if record else 0)
    plant = _flat(_section(over, 'plant'))
    assert plant['lockstep.wait_for_recorder'] is (record and mode == 'lockstep')
    for b in (*blocks.BLOCKS, blocks.RECORDER):
        sim = _flat(_section(over, b.name)).get('use_sim_time', False)
        assert sim is (b.sim_time and mode == 'lockstep'), b.name
    rec = _flat(_section(over, 'recorder'))
    if not record:
        assert 'bag_path' not in rec
        return None
    bag = rec['bag_path']
    assert os.path.isabs(bag), bag
    assert f'bags{os.sep}bags' not in bag, bag
    info = yaml.safe_load(rec['run_info'])
    assert info['controller'] == 'proposed' and info['case'] == 'case2'
    return bag


@pytest.mark.parametrize('record', [True, False])
@pytest.mark.parametrize('mode', registry.MODES)
def test_processes_layout_starts_every_block_once(tmp_path, record, mode):
    entries = _data(tmp_path, 'processes', record, mode=mode)
    expected = ([blocks.RECORDER] if record else []) + list(blocks.BLOCKS)
    assert [(e['package'], e['executable'], e['name']) for e in entries] == \
        [(b.package, b.executable, b.name) for b in expected]
    assert entries[0]['name'] == ('recorder' if record else 'plant')   # recorder first
    assert all(not e['arguments'] for e in entries)
    _check_common(entries, record, mode)


@pytest.mark.parametrize('record', [True, False])
def test_composed_layout_starts_one_eha_system(tmp_path, record):
    entries = _data(tmp_path, 'composed', record)
    assert len(entries) == 1
    e = entries[0]
    assert (e['package'], e['executable']) == ('eha_bringup', 'eha_system')
    assert ('--record' in e['arguments']) is record
    _check_common(entries, record)


def test_bag_path_given_and_default(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    # given, relative: under the working directory, exactly as given (no bags/bags)
    bag = _check_common(_data(tmp_path, 'processes', True, bag_path='bags/mine', sub='a'),
                        True)
    assert bag == str(tmp_path / 'bags' / 'mine')
    bag = _check_common(_data(tmp_path, 'composed', True, bag_path=str(tmp_path / 'x'),
                              sub='b'), True)
    assert bag == str(tmp_path / 'x')
    # default: a new directory under bags/ for each run
    first = _check_common(_data(tmp_path, 'composed', True, sub='c'), True)
    assert Path(first).parent == tmp_path / 'bags'
    assert Path(first).name.startswith('proposed_vfs_case2_lockstep_')
    second = _check_common(_data(tmp_path, 'composed', True, sub='d'), True)
    assert second != first, 'two runs (started within one second) share the default bag'
    time.sleep(1.05)
    third = _check_common(_data(tmp_path, 'composed', True, sub='e'), True)
    assert third not in (first, second)


def test_duration_default_is_the_scenarios_and_can_be_set(tmp_path):
    plant = _flat(_section(_overrides(_data(tmp_path, 'composed', False, sub='a')[0]),
                           'plant'))
    assert plant['duration'] == 30.0
    plant = _flat(_section(_overrides(_data(tmp_path, 'composed', False, duration=2.5,
                                            sub='b')[0]), 'plant'))
    assert plant['duration'] == 2.5


def test_unknown_choices_are_refused(tmp_path):
    with pytest.raises(ValueError):
        _data(tmp_path, 'composed', False, controller='nope')
    with pytest.raises(ValueError):
        _data(tmp_path, 'nope', False)


def test_launch_file_is_derived_from_the_data(tmp_path):
    """Without ``launch``: the file's source turns node_actions_data into its nodes and
    declares an argument for each of its choices. With ``launch``: the description's
    entities as well."""
    src = LAUNCH_FILE.read_text()
    tree = ast.parse(src)
    calls = {ast.unparse(n.func) for n in ast.walk(tree) if isinstance(n, ast.Call)}
    assert 'layouts.node_actions_data' in calls, calls
    assert 'Node' in calls and 'OpaqueFunction' in calls
    consts = {n.value for n in ast.walk(tree) if isinstance(n, ast.Constant)}
    for arg in ('controller', 'trajectory', 'case', 'mode', 'layout', 'record', 'bag_path'):
        assert arg in consts, arg
    # no node list of its own: no block's executable is spelled out in the file
    for b in (*blocks.BLOCKS, blocks.RECORDER):
        assert b.executable not in consts, b.executable

    if importlib.util.find_spec('launch') is None or \
            importlib.util.find_spec('launch_ros') is None:
        return  # only the entity checks below need launch (not installable here)
    from launch import LaunchContext
    from launch.actions import DeclareLaunchArgument, OpaqueFunction
    spec = importlib.util.spec_from_file_location('eha_launch', LAUNCH_FILE)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    ld = mod.generate_launch_description()
    declared = {e.name: e for e in ld.entities if isinstance(e, DeclareLaunchArgument)}
    assert {'controller', 'trajectory', 'case', 'mode', 'layout', 'record',
            'bag_path'} <= set(declared)
    opaque = [e for e in ld.entities if isinstance(e, OpaqueFunction)]
    assert len(opaque) == 1
    for layout in registry.LAYOUTS:
        ctx = LaunchContext()
        for name, arg in declared.items():
            ctx.launch_configurations[name] = arg.default_value[0].perform(ctx) \
                if arg.default_value else ''
        ctx.launch_configurations.update(layout=layout, bag_path=str(tmp_path / layout))
        nodes = [a for a in opaque[0].execute(ctx) if type(a).__name__ == 'Node']
        want = _data(tmp_path, layout, True, bag_path=str(tmp_path / layout), sub=layout)
        assert [(n.node_package, n.node_executable) for n in nodes] == \
            [(w['package'], w['executable']) for w in want]
