"""The bench profile's elements (eha_plant.realism, eha_plant.plant.bench_force,
eha_bringup.system BENCH) against hand-computed values: friction at a given velocity, the
load, the end stop and its contact truth, one period of delay, DAC steps, the valve's null
bias, dead zone and hysteresis, pressure-sensor offset and gain; off by default."""

import math

import numpy as np
import pytest
from eha_bringup.engine import run_in_process
from eha_bringup.scenarios import get_scenario
from eha_plant.block import PlantCore
from eha_plant.plant import NO_MECHANICS, bench_force, end_stop_contact
from test_realism import DEFAULTS, TS, values  # the plant's defaults with realism rows set

from eha_bringup import system
from eha_plant import realism

#: friction only: Fc 100 N, Fs 50 N, vs 0.01 m/s, viscous 300 N s/m, tanh at 1 mm/s
FRICTION = (100.0, 50.0, 0.01, 300.0, 1e-3, 0.0, 0.0, 0.0, 0.0, 1e8, 2e4)


def test_every_bench_row_is_off_by_default():
    rng = np.random.default_rng(0)
    assert realism.actuator_stages(DEFAULTS, TS, rng) == []
    assert realism.sensor_stages(DEFAULTS, TS, rng) == []
    assert realism.mechanics_config(DEFAULTS) is None
    core = PlantCore(DEFAULTS, TS)
    assert core.plant.mechanics is None and core.plant.state == (0.0, 0.0, 0.0)
    assert core.sample(0, 0.0)['/eha/plant/truth'][-1] == 0.0
    # realistic keeps its rows: none of the bench's
    bench_only = set(system.BENCH) - set(system.REALISTIC)
    assert bench_only and not bench_only & set(system.profile_sections('realistic', 3)['plant'])


def test_friction_force_at_a_given_velocity():
    v = 0.02          # 20 mm/s: tanh(20) = 1 to 1e-17, Stribeck term 50 exp(-4)
    expect = -(100.0 + 50.0 * math.exp(-4.0)) - 300.0 * 0.02
    assert bench_force(0.0, v, FRICTION) == pytest.approx(expect, rel=1e-12)
    assert expect == pytest.approx(-106.9158, abs=1e-4)
    assert bench_force(0.0, -v, FRICTION) == pytest.approx(-expect, rel=1e-12)
    # at rest no force; at 0.5 mm/s (half the regularisation velocity) tanh(0.5) of the
    # breakaway level 150 N (Stribeck term nearly 50 N)
    assert bench_force(0.0, 0.0, FRICTION) == 0.0
    slow = -(100.0 + 50.0 * math.exp(-0.0025)) * math.tanh(0.5) - 300.0 * 5e-4
    assert bench_force(0.0, 5e-4, FRICTION) == pytest.approx(slow, rel=1e-12)


def test_external_load_is_a_preloaded_spring():
    ext = list(NO_MECHANICS)
    ext[5], ext[6] = 640.0, 4000.0
    assert bench_force(0.3, 0.0, tuple(ext)) == pytest.approx(-(640.0 + 1200.0))
    # a bench run starts at rest holding it: F(0) = F0 + kl z0
    core = PlantCore(values(load_force=640.0, load_stiffness=4000.0) | {'initial.z': 0.01},
                     TS)
    assert core.plant.state == (0.01, 0.0, 680.0)


def test_end_stop_force_and_contact():
    ext = list(NO_MECHANICS)
    ext[7:11] = (-0.02, 0.32, 1e8, 2e4)
    ext = tuple(ext)
    assert bench_force(0.3, 0.05, ext) == 0.0              # free inside the stroke
    # 0.1 mm beyond the extended stop, moving out at 1 mm/s: -(1e8 1e-4 + 2e4 1e-3)
    assert bench_force(0.3201, 1e-3, ext) == pytest.approx(-(1e4 + 20.0), rel=1e-9)
    # moving back in fast the stop only pushes: no pull
    assert bench_force(0.3201, -1.0, ext) == 0.0
    assert bench_force(-0.0201, 0.0, ext) == pytest.approx(1e4, rel=1e-6)
    assert end_stop_contact(0.3201, ext) == 1.0
    assert end_stop_contact(-0.0201, ext) == -1.0
    assert end_stop_contact(0.1, ext) == 0.0


def test_the_plant_stops_at_the_end_and_truth_reports_contact():
    """Half valve opening towards the extended stop: the piston stops there, at rest at the
    static penetration F / k_stop (F -> A Ps = 6400 N: 64 um), the impact overshooting it
    by less than that, and truth says contact."""
    v = values(stroke_min=-0.02, stroke_max=0.32) | {'initial.z': 0.3,
                                                      'disturbance.enabled': False}
    core = PlantCore(v, TS)
    zs, contact = [], []
    for k in range(400):
        truth = core.sample(k, k * TS)['/eha/plant/truth']
        zs.append(core.plant.state[0])
        contact.append(truth[-1])
        core.advance(5.0)
    z, v, F = core.plant.state
    assert abs(v) < 1e-4                             # at rest on the stop
    assert F == pytest.approx(6400.0, rel=1e-3)
    assert z - 0.32 == pytest.approx(F / 1e8, rel=1e-3)
    assert 0.32 < max(zs) <= 0.32 + 2 * 6400.0 / 1e8
    assert contact[0] == 0.0 and contact[-1] == 1.0


def test_compute_delay_is_exactly_one_period():
    cmds = [0.3, -0.2, 0.7, 0.1]
    delayed = PlantCore(values(compute_delay=True), TS)
    plain = PlantCore(DEFAULTS, TS)
    applied = [delayed.advance(u) for u in cmds]
    assert applied == [0.0, 0.3, -0.2, 0.7]
    for u in [0.0, *cmds[:-1]]:
        plain.advance(u)
    assert delayed.plant.state == plain.plant.state


def test_compute_delay_in_the_closed_loop():
    """The engine's command u_k reaches the plant over step k+1: the delayed plant, fed the
    recorded commands one step late without delay, has the same trajectory."""
    sc = get_scenario('vfs', 'case1')
    sec = (system.profile_sections('ideal', compute_delay=True),)
    r = run_in_process('dbc', sc, None, 0.2, sections=sec)
    v = dict(DEFAULTS)
    v['initial.z'] = 0.01
    v.update({k: val for k, val in system.scenario_sections(sc)['plant'].items()})
    plain = PlantCore(v, TS)
    z = []
    for u in [0.0, *r.u[:-1]]:
        z.append(plain.plant.state[0])
        plain.advance(u)
    assert np.array_equal(np.array(z), r.z_true)


def test_dac_steps():
    (dac,) = realism.actuator_stages(values(dac_quantum=20.0 / 4096), TS, None)
    q = 20.0 / 4096                                  # 4.8828125 mV, exact in binary
    for u, expect in ((0.003, q), (0.0024, 0.0), (0.0025, q), (-0.0075, -2 * q),
                      (10.0, 10.0), (0.1, 20 * q)):
        assert dac(0.0, u) == expect


def test_valve_null_bias_and_dead_zone():
    (vi,) = realism.actuator_stages(values(valve_null_bias=0.05), TS, None)
    assert vi(0.0, 0.0) == 0.05 and vi(0.0, -0.05) == 0.0
    (vi,) = realism.actuator_stages(values(valve_deadband=0.02), TS, None)
    for u, expect in ((0.01, 0.0), (-0.019, 0.0), (0.05, 0.03), (-0.05, -0.03)):
        assert vi(0.0, u) == pytest.approx(expect, abs=1e-15)


def test_valve_hysteresis_is_a_play_of_its_width():
    (vi,) = realism.actuator_stages(values(valve_hysteresis=0.1), TS, None)
    seq = [(0.0, 0.0), (0.2, 0.15), (0.1, 0.15), (0.0, 0.05), (-0.2, -0.15), (-0.1, -0.15)]
    for u, expect in seq:
        assert vi(0.0, u) == pytest.approx(expect, abs=1e-15), u
    # the same command gives two outputs, by direction: the loop's width is h
    (vi,) = realism.actuator_stages(values(valve_hysteresis=0.1), TS, None)
    up = [vi(0.0, u) for u in (0.0, 0.5, 0.2)][-1]
    down = [vi(0.0, u) for u in (-0.5, 0.2)][-1]
    assert up - down == pytest.approx(0.1)


def test_pressure_sensor_offset_and_gain():
    A, Ps = DEFAULTS['plant.A'], DEFAULTS['plant.Ps']
    (s,) = realism.sensor_stages(values(p_sensors=2, p1_gain=1.01, p1_offset=1000.0,
                                        p2_gain=0.99, p2_offset=-500.0), TS,
                                 np.random.default_rng(0))
    F = 800.0
    p1, p2 = 0.5 * (Ps + F / A), 0.5 * (Ps - F / A)
    expect = A * ((1.01 * p1 + 1000.0) - (0.99 * p2 - 500.0))
    assert s(0.0, (0.0, 0.0, F))[2] == pytest.approx(expect, rel=1e-12)
    # = F + A (0.01 P1 + 0.01 P2 + 1500 Pa): 800 N + 4e-4 (160 kPa + 1.5 kPa) = 864.6 N
    assert expect == pytest.approx(F + A * (0.01 * p1 + 0.01 * p2 + 1500.0), rel=1e-12)
    assert expect == pytest.approx(864.6, rel=1e-9)
    (s1,) = realism.sensor_stages(values(p_sensors=1, p1_gain=0.98, p1_offset=2e4), TS,
                                  np.random.default_rng(0))
    assert s1(0.0, (0.0, 0.0, F))[2] == pytest.approx(0.98 * F + A * 2e4, rel=1e-12)


def test_bench_profile_on_top_of_realistic_and_random_draws_by_seed():
    b = system.profile_sections('bench', 4)
    r = system.profile_sections('realistic', 4)
    # the same nominal models; the fault monitor's thresholds are each profile's own
    strip = {'plant', 'fault_monitor'}
    assert {k: v for k, v in b.items() if k not in strip} == {
        k: v for k, v in r.items() if k not in strip}
    monitor_rows = set(system.monitor_sections('bench')['fault_monitor'])
    assert {k: v for k, v in b['fault_monitor'].items() if k not in monitor_rows} == {
        k: v for k, v in r['fault_monitor'].items() if k not in monitor_rows}
    assert b['plant']['realism.compute_delay'] is True
    assert b['plant']['realism.z_quantum'] == 1e-6          # the 1 um encoder
    d1 = system.profile_sections('bench', 1, random_mismatch=True)
    d2 = system.profile_sections('bench', 2, random_mismatch=True)
    assert d1 == system.profile_sections('bench', 1, random_mismatch=True)
    for name, (lo, hi) in system.BENCH_RANGE.items():
        assert lo <= d1['plant'][name] <= hi
        assert d1['plant'][name] != d2['plant'][name]
    # the realistic part of a bench draw is the realistic draw of that seed
    rr = system.profile_sections('realistic', 1, random_mismatch=True)
    assert d1['plant']['realism.valve_gain'] == rr['plant']['realism.valve_gain']
    assert d1['position_loop'] == rr['position_loop']
    with pytest.raises(ValueError):
        system.profile_sections('benchx')


def test_bench_run_stays_inside_the_stroke():
    """vfs in bench (-10..21 mm inside the -20..320 mm stroke): no contact, and the bench
    forces act (the true force carries the load)."""
    sc = get_scenario('vfs', 'case1')
    r = run_in_process('bsmcdo', sc, None, 1.0, sections=(system.profile_sections('bench'),))
    assert np.all(r.data['end_stop'] == 0.0)
    assert r.F_true.mean() > 500.0
