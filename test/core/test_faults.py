"""Fault registry, profiles and plant stages (docs/faults.md): every type's profile against
hand-computed values, its effect on the plant, sensor faults on /eha/state only, refusals."""

import dataclasses
import math

import numpy as np
import pytest
from eha_bringup.engine import block_values
from eha_bringup.scenarios import get_scenario
from eha_plant.fault import FaultProfile, LeakageFault
from eha_plant.parameters import PlantParameters

from eha_bringup import system
from eha_common import blocks, registry
from eha_common import topics as T
from eha_plant import dynamics

TS = 1e-3


def plant_values(**over):
    """The plant's values of vfs/case1 with plant rows overridden (names with '.' as '__')."""
    values = block_values('proposed', get_scenario('vfs', 'case1'))['plant']
    for k, v in over.items():
        name = k.replace('__', '.')
        assert name in values, name
        values[name] = v
    return values


def core(**over):
    return blocks.PLANT.make_core(plant_values(**over), TS)


def test_every_fault_type_is_declared_on_the_plant_with_its_ranges():
    specs = {s.name: s for s in blocks.PLANT.param_specs()}
    truth = T.LAYOUTS[T.TRUTH]
    codes = set()
    for f in registry.FAULT_TYPES.values():
        assert f.code and f.code not in codes and f.code & (f.code - 1) == 0, f.name
        codes.add(f.code)
        registry.load(f.profile)
        assert f.service.startswith('/eha/plant/')
        assert f.stage in ('flow', 'actuator', 'sensor')
        for name, (default, _unit, lo, hi) in f.parameters.items():
            spec = specs[f.param(name)]
            assert spec.default == default, (f.name, name)
            if not isinstance(default, str):
                assert (spec.min, spec.max) == (lo, hi), (f.name, name)
                assert spec.check(hi * 2 + 1 if hi > 0 else 1.0) is not None
            else:
                assert spec.check('nope') is not None and spec.choices
        for field in f.truth:
            assert field in truth, field
    assert len(set(truth)) == len(truth)
    names = [n for t in T.SAMPLED_TOPICS for n in T.FIELDS[t]]
    assert len(names) == len(set(names)), 'field names unique across topics'


def test_unknown_fault_type_is_refused():
    with pytest.raises(ValueError, match='unknown fault type'):
        registry.fault_type('nope')
    assert registry.fault_names(1 | 8) == ('leakage', 'position_sensor')


def test_leakage_numbers_unchanged():
    # the rows and the eq. 6 profile of before the registry
    specs = {s.name: s for s in blocks.PLANT.param_specs()}
    assert specs['fault.cf0'].default == 3.5e-11 and specs['fault.alpha'].default == 10.0
    assert specs['fault.t0'].default == -1.0
    f = LeakageFault(3.5e-11, 10.0, 10.0)
    assert f.cf(9.999) == 0.0
    assert f.cf(10.1) == pytest.approx((1 - math.exp(-1.0)) * 3.5e-11, rel=1e-15)
    # the former case2, kept as case2-mild; case2 is a leak that matters (docs/faults.md 5)
    assert registry.CASES['case2-mild'].fault_parameters == (('alpha', 10.0), ('cf0', 3.5e-11))
    assert registry.CASES['case2'].fault_parameters == (('alpha', 10.0), ('cf0', 6e-8))


def test_profile_exponential_step_and_clearing():
    p = FaultProfile(alpha=10.0, t0=1.0, t_clear=2.0)
    assert p.level(0.999) == 0.0
    assert p.level(1.0) == 0.0
    assert p.level(1.1) == pytest.approx(1.0 - math.exp(-1.0), rel=1e-14)
    assert p.level(1.5) == pytest.approx(1.0 - math.exp(-5.0), rel=1e-14)
    assert p.level(2.0) == 0.0 and not p.on(2.5)
    step = FaultProfile(alpha=0.0, t0=0.5)
    assert step.level(0.49) == 0.0 and step.level(0.5) == 1.0 and step.level(100.0) == 1.0
    step.clear()
    assert not step.active and step.level(1.0) == 0.0
    with pytest.raises(ValueError):
        FaultProfile(alpha=-1.0)
    with pytest.raises(ValueError):
        step.start(-1.0)


def test_valve_loe_halves_the_flow_for_the_same_u_and_pressure():
    c = core(faults__valve_loe__t0=0.0, faults__valve_loe__rho=0.5)
    p = PlantParameters()
    for u in (0.7, -1.3):
        applied = c.actuator(0.0, u)
        assert applied == 0.5 * u
        for p_l in (0.0, 2e6, -3e6):
            assert dynamics.valve_flow(applied, p_l, p) == pytest.approx(
                0.5 * dynamics.valve_flow(u, p_l, p), rel=1e-15)
    # the derivative of F: the same as a healthy plant driven with u / 2, bit for bit
    healthy = core()
    for _k in range(5):
        c.advance(0.8)
        healthy.advance(0.4)
        assert c.plant.state == healthy.plant.state
    tr = c.sample(5, 5 * TS)[T.TRUTH]
    fields = dict(zip(T.LAYOUTS[T.TRUTH], tr, strict=True))
    assert fields['loe_rho'] == 0.5 and fields['fault_code'] == 2 and fields['fault_active'] == 1


def test_valve_loe_exponential_onset():
    c = core(faults__valve_loe__t0=0.0, faults__valve_loe__rho=0.5,
             faults__valve_loe__alpha=10.0)
    t = 0.1
    rho = 1.0 - 0.5 * (1.0 - math.exp(-10.0 * t))
    assert c.fault_stages['valve_loe'].now(t) == pytest.approx(rho, rel=1e-14)
    assert c.actuator(t, 2.0) == pytest.approx(2.0 * rho, rel=1e-14)


def test_valve_bias_adds_to_u():
    c = core(faults__valve_bias__t0=0.0, faults__valve_bias__bias=0.05)
    healthy = core()
    for _ in range(3):
        c.advance(0.3)
        healthy.advance(0.35)
        assert c.plant.state == pytest.approx(healthy.plant.state, rel=1e-12, abs=1e-15)


def _sensor_run(**over):
    c = core(**over)
    rows = []
    for k in range(400):
        t = k * TS
        out = c.sample(k, t)
        rows.append((t, out[T.STATE], dict(zip(T.LAYOUTS[T.TRUTH], out[T.TRUTH],
                                               strict=True))))
        c.advance(0.5 * math.sin(20 * t))
    return rows


@pytest.mark.parametrize('mode', ['bias', 'drift', 'stuck'])
def test_position_sensor_changes_the_state_not_the_truth(mode):
    over = dict(faults__position_sensor__t0=0.2, faults__position_sensor__mode=mode,
                faults__position_sensor__bias=2e-3, faults__position_sensor__drift=0.01)
    faulty, healthy = _sensor_run(**over), _sensor_run()
    held = None
    for (t, y, tr), (_, y0, _tr0) in zip(faulty, healthy, strict=True):
        # the true state is the healthy plant's: open loop, the sensor does not act on it
        assert (tr['z_true'], tr['v_true'], tr['F_true']) == tuple(y0)
        assert y[1:] == y0[1:]
        if t < 0.2 - 1e-12:
            assert y == y0 and tr['z_meas_err'] == 0.0 and tr['fault_code'] == 0
            last = y[0]
            continue
        assert tr['fault_code'] == 8
        if mode == 'bias':
            assert y[0] - y0[0] == pytest.approx(2e-3, abs=1e-15)
        elif mode == 'drift':
            assert y[0] - y0[0] == pytest.approx(0.01 * (t - 0.2), abs=1e-12)
        else:
            held = last if held is None else held
            assert y[0] == held
        assert tr['z_meas_err'] == pytest.approx(y[0] - tr['z_true'], abs=1e-15)


@pytest.mark.parametrize('mode', ['bias', 'gain'])
def test_pressure_sensor_changes_the_state_not_the_truth(mode):
    over = dict(faults__pressure_sensor__t0=0.1, faults__pressure_sensor__mode=mode,
                faults__pressure_sensor__bias=1e5, faults__pressure_sensor__gain=0.8)
    A = PlantParameters().A
    for (t, y, tr), (_, y0, _tr0) in zip(_sensor_run(**over), _sensor_run(), strict=True):
        assert (tr['z_true'], tr['v_true'], tr['F_true']) == tuple(y0)
        if t < 0.1 - 1e-12:
            assert y == y0
        elif mode == 'bias':
            assert y[2] - y0[2] == pytest.approx(A * 1e5, rel=1e-9)
        else:
            assert y[2] == pytest.approx(0.8 * y0[2], rel=1e-12, abs=1e-12)
        assert tr['F_meas_err'] == pytest.approx(y[2] - y0[2], abs=1e-9)


def test_services_start_clear_and_refuse_through_the_core():
    c = core()
    prof = c.fault_profile('valve_bias')
    assert not c.fault_active(0.5, 'valve_bias')
    prof.start(0.5)
    assert c.fault_active(0.5, 'valve_bias') and c.fault_code(0.5) == 4
    prof.clear()
    assert c.fault_code(0.6) == 0
    # live change of a parameter reaches the stage
    values = plant_values(faults__valve_bias__bias=0.1, faults__valve_bias__t0=0.0)
    c.apply(values)
    assert c.actuator(0.01, 0.0) == 0.1


def test_scenario_yaml_schedules_any_combination():
    sections = system.scenario_sections(get_scenario('vfs', 'case2'))
    over = {'plant': {'faults.valve_loe.t0': 2.0, 'faults.position_sensor.t0': 3.0}}
    values = system.resolve(blocks.PLANT, sections, over)
    c = blocks.PLANT.make_core(values, TS)
    assert c.fault_code(2.5) == 2 and c.fault_code(3.5) == 2 | 8 and c.fault_code(10.5) == 11


def test_fault_severity_scales_each_magnitude_about_its_neutral_value():
    rows = registry.fault_rows('valve_loe', 0.5)
    assert rows['faults.valve_loe.t0'] == 10.0
    assert rows['faults.valve_loe.rho'] == 1.0 - 0.5 * (1.0 - dict(
        registry.CASES['valve_loe'].fault_parameters)['rho'])
    base = dict(registry.CASES['case2'].fault_parameters)['cf0']
    assert registry.fault_rows('case2', 3.0)['fault.cf0'] == 3.0 * base
    assert registry.fault_rows('case2', 0.0) == {} and registry.fault_rows('case1', 2.0) == {}
    for bad in (-1.0, math.nan, math.inf):
        with pytest.raises(ValueError, match='severity'):
            registry.fault_rows('case2', bad)
    with pytest.raises(ValueError, match='outside'):
        registry.fault_rows('valve_loe', 1e3)       # rho below its range


def test_fault_severity_zero_is_the_fault_free_twin_bit_for_bit():
    from eha_bringup.engine import run_in_process
    ref = run_in_process('proposed', get_scenario('vfs', 'case1'), duration=0.3)
    for case in registry.CASE_NAMES:
        sc = get_scenario('vfs', case, 0.0)
        assert sc.t_fault is None and sc.fault is None and sc.staged == ()
        twin = run_in_process('proposed', dataclasses.replace(sc, case='case1'), duration=0.3)
        for name, col in ref.data.items():
            assert np.array_equal(col, twin.data[name]), (case, name)
    # a staged case schedules its fault through the plant rows
    sc = get_scenario('vfs', 'valve_bias', 2.0)
    values = system.resolve(blocks.PLANT, system.scenario_sections(sc))
    assert values['faults.valve_bias.t0'] == 10.0 and sc.t_fault == 10.0
    assert values['faults.valve_bias.bias'] == 2.0 * dict(
        registry.CASES['valve_bias'].fault_parameters)['bias']
