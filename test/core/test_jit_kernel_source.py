"""The jitted kernel is generated from the block table and the blocks' declared steps
(eha_bringup.kernel_source): it names no law of its own, wires what the declarations say,
and refuses a declaration the table cannot wire, naming the block and the name."""

import inspect
import re

import pytest
from eha_bringup.scenarios import get_scenario
from eha_common.registry import BUILTIN_CONTROLLERS
from eha_plant.jit import JitStep

from eha_bringup import jit_engine, kernel_source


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


def test_the_engine_and_the_generator_name_no_law():
    names = _law_names()
    assert {'ntsmc_law', 'actor_critic_law', 'dbc_outer', 'pidff_outer', 'adrc_outer',
            'mismatched_step', 'matched_step'} <= names
    for module in (jit_engine, kernel_source):
        text = inspect.getsource(module)
        found = sorted(n for n in names if re.search(rf'\b{n}\b', text))
        assert not found, (module.__name__, found)
        assert 'OUTER_LAWS' not in text and 'outer_law ==' not in text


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
