"""No upward strings unchecked (issue 22): every 'module:attr' string of the block table and
the registries (eha_common.blocks.references) resolves, and a wrong one fails at start-up (the
``eha`` command, every node executable through eha_common.node_process.run) with its entry,
where it is written and the bad name, before anything is built."""

import dataclasses
import signal

import pytest

from eha_bringup import cli
from eha_common import blocks, node_process, registry


def test_every_string_resolves_to_what_it_must_name():
    refs = blocks.references()
    # every block (and the recorder) has a core and rows; every controller two laws; every
    # fault type a profile
    assert len(refs) == 2 * (len(blocks.BLOCKS) + 1) + 2 * len(registry.controllers()) + \
        len(registry.FAULT_TYPES)
    blocks.check_references()
    blocks.check_references(load_modules=True)


def _with_plant(monkeypatch, **change):
    bad = dataclasses.replace(blocks.PLANT, **change)
    monkeypatch.setattr(blocks, 'BLOCKS', (bad, *blocks.BLOCKS[1:]))


@pytest.mark.parametrize('load_modules', [False, True])
def test_a_wrong_attribute_names_its_entry(monkeypatch, load_modules):
    _with_plant(monkeypatch, core='eha_plant.block:PlantCorr')
    with pytest.raises(blocks.BadReference) as err:
        blocks.check_references(load_modules)
    text = str(err.value)
    assert "blocks.BLOCKS['plant'].core = 'eha_plant.block:PlantCorr'" in text
    assert "module eha_plant.block defines no 'PlantCorr'" in text
    assert text.count(' = ') == 1               # only the bad entry


def test_a_wrong_module_and_a_wrong_form(monkeypatch):
    _with_plant(monkeypatch, core='eha_plant.blok:PlantCore', params='eha_plant.model_params')
    with pytest.raises(blocks.BadReference) as err:
        blocks.check_references()
    text = str(err.value)
    assert "blocks.BLOCKS['plant'].core = 'eha_plant.blok:PlantCore': no module " \
        "'eha_plant.blok'" in text
    assert "blocks.BLOCKS['plant'].params = 'eha_plant.model_params': not of the form" in text
    _with_plant(monkeypatch, core='eha_nowhere.block:PlantCore')
    with pytest.raises(blocks.BadReference, match="no module 'eha_nowhere.block'"):
        blocks.check_references()


def test_loading_checks_what_a_name_names(monkeypatch):
    # a name that exists but is not a tuple of rows: only the full load can tell
    _with_plant(monkeypatch, params='eha_plant.model_params:plant_parameters')
    blocks.check_references()
    with pytest.raises(blocks.BadReference, match='not a tuple of eha_common.params.ParamSpec'):
        blocks.check_references(load_modules=True)


def test_controllers_and_fault_types_are_checked(monkeypatch):
    entries = dict(registry.controllers())
    entries['mine'] = registry.ControllerEntry('mine', 'Mine', 'eha_controller.ntsmc:NTSMCOutr',
                                               'eha_controller.pidff:PIDFFInner')
    monkeypatch.setattr(registry, '_controllers', entries)
    faults = dict(registry.FAULT_TYPES)
    faults['valve_bias'] = dataclasses.replace(faults['valve_bias'],
                                               profile='eha_plant.faults:ValveBais')
    monkeypatch.setattr(registry, 'FAULT_TYPES', faults)
    with pytest.raises(blocks.BadReference) as err:
        blocks.check_references()
    text = str(err.value)
    assert "entry point 'mine' of eha.controllers.outer = 'eha_controller.ntsmc:NTSMCOutr'" \
        in text
    assert "registry.FAULT_TYPES['valve_bias'].profile = 'eha_plant.faults:ValveBais'" in text
    assert text.startswith('unresolved names')


def test_a_built_in_entry_says_where_it_is_written():
    where = blocks._written_at("blocks.BLOCKS['plant'].core", blocks.PLANT.core)
    path, line = where.strip(' ()').rsplit(':', 1)
    assert path == blocks.__file__
    assert f"'{blocks.PLANT.core}'" in open(path).read().splitlines()[int(line) - 1]
    where = blocks._written_at("registry.FAULT_TYPES['leakage'].profile",
                               registry.FAULT_TYPES['leakage'].profile)
    assert where.strip(' ()').rsplit(':', 1)[0] == registry.__file__
    assert blocks._written_at("entry point 'x' of eha.controllers.outer", 'a.b:C') == ''


def test_a_node_executable_stops_at_start_up(monkeypatch, capsys):
    _with_plant(monkeypatch, core='eha_plant.block:PlantCorr')
    built = []
    handlers = signal.getsignal(signal.SIGINT), signal.getsignal(signal.SIGTERM)
    try:
        code = node_process.run(lambda: built.append(1), name='plant')
    finally:
        signal.signal(signal.SIGINT, handlers[0])
        signal.signal(signal.SIGTERM, handlers[1])
    assert code == 2 and not built
    err = capsys.readouterr().err
    assert err.startswith('[plant] error: unresolved name')
    assert "'eha_plant.block:PlantCorr'" in err


def test_the_eha_command_stops_at_start_up(monkeypatch, capsys):
    _with_plant(monkeypatch, core='eha_plant.block:PlantCorr')
    assert cli.main(['sim', '--duration', '0.01', '--quiet']) == 2
    err = capsys.readouterr().err
    assert err.startswith('eha sim: error: unresolved name')
    assert "blocks.BLOCKS['plant'].core = 'eha_plant.block:PlantCorr'" in err


def test_what_a_source_binds_at_module_level():
    text = ('"""Doc."""\nimport os.path as osp\nfrom x import (a,\n    b as c)\n'
            'ROWS: tuple = ()\nclass Core:\n    inner = 1\n'
            'def make():\n    local = 2\n'
            'if osp:\n    LATE = 3\nelse:\n    def other():\n        pass\n'
            'try:\n    import numpy as np\nexcept ImportError:\n    np = None\n'
            'X, (Y, Z) = 1, (2, 3)\nW == 1\n')
    for name in ('osp', 'a', 'c', 'ROWS', 'Core', 'make', 'LATE', 'other', 'np', 'X', 'Z'):
        assert blocks._defines('m.py', text, name), name
    for name in ('b', 'inner', 'local', 'W', 'Doc', 'os'):
        assert not blocks._defines('m.py', text, name), name
