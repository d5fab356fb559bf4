"""The jitted kernel is generated from the block table, the plant's stage chains and the
blocks' and stages' declared steps (eha_bringup.kernel_source): it names no law and no stage
of its own, wires what the declarations say, and refuses a declaration the table cannot
wire, naming the block and the name."""

import inspect
import re

import numpy as np
import pytest
from eha_bringup.scenarios import get_scenario
from eha_common.registry import BUILTIN_CONTROLLERS
from eha_plant.jit import JitStep

from eha_bringup import jit_engine, kernel_source, system
from eha_common import blocks
from eha_plant import stages


def _steps(controller):
    _, ts, values = jit_engine.prepare(controller, get_scenario('vfs', 'case1'), None, 0.1,
                                       None, ())
    return jit_engine._cores(values, ts, plant=False).steps


def _law_names():
    """The @jitable functions the built-in controllers' and observers' steps call."""
    names = set()
    for c in BUILTIN_CONTROLLERS:
        names |= {s.function.__name__ for s in _steps(c.name).values()}
    return names


def _assert_the_engine_names_none_of(names, *texts):
    """Neither jit_engine's nor kernel_source's source names any of ``names`` (as a word)
    or holds any of ``texts``."""
    for module in (jit_engine, kernel_source):
        src = inspect.getsource(module)
        found = sorted(n for n in names if re.search(rf'\b{n}\b', src))
        found += [x for x in texts if x in src]
        assert not found, (module.__name__, found)


def test_the_engine_and_the_generator_name_no_law():
    names = _law_names()
    assert {'ntsmc_law', 'actor_critic_law', 'dbc_outer', 'pidff_outer', 'adrc_outer',
            'mismatched_step', 'matched_step'} <= names
    _assert_the_engine_names_none_of(names, 'OUTER_LAWS', 'outer_law ==')


def test_each_kernel_calls_the_declared_functions_of_its_controller_only():
    for c in BUILTIN_CONTROLLERS:
        steps = _steps(c.name)
        text, recorded, _names = kernel_source.source(steps)
        called = set(re.findall(r'^from \S+ import (\w+) as f\d+_', text, re.MULTILINE))
        assert called == {s.function.__name__ for s in steps.values()}, c.name
        assert set(steps) == {'mismatched_observer', 'matched_observer', 'position_loop',
                              'force_loop'}, c.name      # the monitor declares none
        # what the monitor reads is recorded for it
        assert {'z', 'v', 'F', 'sigma1_hat', 'sigma2_hat', 'u'} <= set(recorded)


def test_a_controller_without_observers_gets_zero_estimates_as_parameters():
    steps = _steps('dbc')      # uses_observers=False: 0.0 shadows the estimate
    text = kernel_source.source(_steps('proposed'))[0]
    assert 'p_sigma1_hat' in text and 'p_sigma2_hat' in text
    assert steps['position_loop'].params.get('sigma1_hat', None) == 0.0
    assert 'sigma1_hat' not in _steps('proposed')['position_loop'].params


def _bad(step):
    steps = _steps('bsmcdo')
    steps['force_loop'] = step
    kernel_source.source(steps)


def test_a_wrong_declaration_fails_naming_the_block_and_the_name():
    good = _steps('bsmcdo')['force_loop']
    with pytest.raises(ValueError, match=r"block 'force_loop'.*reads 'sigma1_hat'"):
        _bad(JitStep(good.function, ('gains', 'params', 'v', 'F', 'sigma1_hat'),
                     good.outputs, good.params))
    with pytest.raises(ValueError, match=r"block 'force_loop'.*returns 'alpha2'"):
        _bad(JitStep(good.function, good.args, ('u', 'alpha2'), good.params))
    with pytest.raises(ValueError, match='module-level function'):
        _bad(JitStep(lambda *a: a, good.args, good.outputs, good.params))
    with pytest.raises(ValueError, match="read 'u' of step k-1, which no jitted step returns"):
        _bad(JitStep(good.function, good.args, ('_', 'e3'), good.params))


def _plant(profile, plant=None):
    sections = (system.profile_sections(profile, 3, random_mismatch=profile != 'ideal'),
                {'plant': plant or {}})
    _, ts, values = jit_engine.prepare('proposed', get_scenario('vfs', 'case1'), None, 0.1,
                                       None, sections)
    return blocks.PLANT.make_core(values['plant'], ts)


def test_the_plant_part_is_the_stage_chains_declared_steps_in_order():
    """Each chain's classes (eha_plant.stages.CHAINS) in order, each calling the function its
    stage declares, the sensors before the blocks, the actuators after the clamp; the
    generator and the engine name no stage and no stage function."""
    core = _plant('bench', {'realism.valve_gain': 0.9})
    declared = jit_engine.plant_steps(core)
    assert [s.present for s in declared['actuator']] == [True] * 4 + [True] * 3
    text = kernel_source.source(_steps('proposed'), plant=declared)[0]
    called = re.findall(r'^ +\w[\w, ]* = g([as])(\d+)_(\w+)\(', text, re.MULTILINE)
    expect = [(k[0], str(j), s.step.function.__name__) for k in ('sensor', 'actuator')
              for j, s in enumerate(declared[k])]
    assert called == expect
    body = text[text.index('for k in range(n):'):]
    assert body.index('gs0_') < body.index('f0_') < body.index('valve_clamp') \
        < body.index('ga0_')
    names = {s.step.function.__name__ for k in declared for s in declared[k]}
    names |= {cls.__name__ for k in stages.CHAINS for cls in stages.CHAINS[k]}
    assert {'sensors_step', 'valve_step', 'quantise', 'position_fault', 'Sensors'} <= names
    _assert_the_engine_names_none_of(names, '_NO_SENSORS', 'kernel_config')


def test_absent_stages_declare_the_names_and_types_of_present_ones():
    """One kernel text (one compile) for every profile: an absent stage's declaration
    (``jit_off``) has the present one's names and argument types; it is skipped."""
    ideal, bench = (jit_engine.plant_steps(_plant(p)) for p in ('ideal', 'bench'))
    assert not any(s.present for s in ideal['actuator'][:5] + ideal['sensor'][:1])
    assert all(s.present for s in bench['sensor'])
    steps = _steps('proposed')
    assert kernel_source.source(steps, plant=ideal) == kernel_source.source(steps, plant=bench)
    k = kernel_source.kernel(steps, ideal)
    for a, b in zip(k.args(steps, 5, ideal), k.args(steps, 5, bench), strict=True):
        assert type(a) is type(b), (a, b)
        if isinstance(a, tuple):
            assert [type(x) for x in a] == [type(x) for x in b], (a, b)
        if isinstance(a, np.ndarray):
            assert (a.dtype, a.ndim, a.flags.c_contiguous) == (b.dtype, b.ndim, True)


def test_a_stage_outside_the_chains_is_refused_naming_it():
    core = _plant('ideal')
    core.actuator.stages.append(type('Extra', (), {'__call__': lambda s, t, u: u})())
    with pytest.raises(ValueError, match=r"actuator stages \['Extra'\] are not in "):
        jit_engine.plant_steps(core)
