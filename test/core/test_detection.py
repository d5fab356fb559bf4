"""The fault monitor's calibrated thresholds (eha_bringup.detection, config/monitor.yaml) and
its jitted post-pass (eha_observers.monitor.run_monitor) against the node's core."""

import numpy as np
import pytest
from eha_bringup.commands.detect import _source_config, read_levels
from eha_bringup.engine import prepare, run_in_process
from eha_bringup.scenarios import get_scenario
from eha_common.registry import controller_names, fault_names
from eha_observers.monitor import applied, run_monitor

from eha_bringup import detection, gainsets, jit_engine, system
from eha_common import registry

MONITOR_OUT = ('alarm', 'alarm_code', 'cf_hat', 'rho_hat', 'bias_hat', 'kin_residual')
READ = ('z', 'v', 'F', 'sigma1_hat', 'sigma2_hat', 'u')
#: thresholds every run crosses: the flow checks' pending decision and a sensor check
TIGHT = {'fault_monitor': {'monitor.cf_threshold': 0.0, 'monitor.sigma1_threshold': 1e-3,
                           'monitor.isolate_window': 0.2, 'monitor.learn_time': 1.2}}


def _tuned(controller):
    return gainsets.load('tuned', controller)


@pytest.mark.parametrize('profile', ['ideal', 'realistic'])
@pytest.mark.parametrize('thresholds', ['calibrated', 'tight'])
def test_jitted_monitor_equals_the_python_monitor(profile, thresholds):
    sc = get_scenario('vfs', 'case2-severe')
    sections = (system.profile_sections(profile, 11, random_mismatch=profile == 'realistic'),
                {'plant': {'fault.t0': 1.5}}, TIGHT if thresholds == 'tight' else {})
    alarms = 0
    for ctl in controller_names():
        a = run_in_process(ctl, sc, _tuned(ctl), 3.0, sections=sections).data
        b = jit_engine.run(ctl, sc, _tuned(ctl), 3.0, sections=sections, fallback=False,
                           monitor=True).data
        for name in READ + MONITOR_OUT:
            assert np.array_equal(a[name], b[name]), (ctl, name)
        alarms += a['alarm'].max() > 0
    if thresholds == 'tight':
        assert alarms == len(controller_names())


def test_monitor_pass_over_the_python_engine_arrays():
    """run_monitor over a staged fault's run (which the kernel does not cover) equals what the
    engine's monitor core published, step for step."""
    sc = get_scenario('vfs', 'case1')
    sections = (system.profile_sections('realistic', 5, random_mismatch=True),
                {'plant': {'faults.position_sensor.t0': 1.5,
                           'faults.position_sensor.mode': 'stuck'}})
    a = run_in_process('proposed', sc, _tuned('proposed'), 2.5, sections=sections).data
    _n, ts, values = prepare('proposed', sc, _tuned('proposed'), 2.5, sections=sections)
    out = run_monitor(values['fault_monitor'], ts, *(a[k] for k in ('t',) + READ))
    for name in MONITOR_OUT:
        assert np.array_equal(a[name], out[name]), name


@pytest.mark.parametrize('profile', ['realistic', 'bench'])
@pytest.mark.parametrize('controller', controller_names())
def test_a_stuck_position_sensor_is_detected(controller, profile):
    """realistic and bench: the velocity is differenced from the encoder before the fault
    stage, so a stuck encoder leaves v moving while z stops (the velocity model's
    residual, eha_observers.monitor)."""
    sc = get_scenario('vfs', 'case1')
    onset = 2.0
    sections = (system.profile_sections(profile, detection.HELD_OUT_BASE + 1,
                                        random_mismatch=True),
                {'plant': {'faults.position_sensor.t0': onset,
                           'faults.position_sensor.mode': 'stuck'}})
    gains = gainsets.load(system.DEFAULT_GAINS[profile], controller)
    d = run_in_process(controller, sc, gains, 3.0, sections=sections).data
    t = d['t']
    assert d['alarm'][t < onset].max() == 0.0, 'no alarm before the onset'
    on = np.nonzero(d['alarm'] > 0.5)[0]
    assert on.size, 'detected'
    assert 0.0 <= t[on[0]] - onset < 0.2
    assert fault_names(d['alarm_code'][on[0]])[0] == 'position_sensor'


def test_no_alarm_in_fault_free_realistic_runs():
    """Held-out seeds (not calibration seeds), full 30 s runs, every controller in turn."""
    assert system.profile_sections('realistic', 0)['fault_monitor'], 'calibrated thresholds'
    # the controllers the calibration covers (docs/faults.md: not pidff, adrc)
    ctls = system.monitor_calibration('realistic', _source_config() / 'monitor.yaml')[
        'controllers']
    for i in range(6):
        ctl = ctls[i % len(ctls)]
        seed = detection.HELD_OUT_BASE + 500 + i
        assert seed >= len(detection.calibration_seeds('realistic'))
        d, _v, _o = detection.run_case(ctl, ('vfs', 'ramp')[i % 2], 'case1', 1.0,
                                       'realistic', seed, gains=_tuned(ctl))
        assert d['alarm'].max() == 0.0, (ctl, seed)


def test_a_check_trips_exactly_above_its_trip_level():
    """The calibration's statistic: an alarm iff the threshold is below the trip level."""
    d, values, _o = detection.run_case('dbc', 'vfs', 'case1', 1.0, 'ideal', 0, duration=4.0)
    level = detection.trip_levels(d['t'], d['residuals'], d['kin_raw'], values)
    lv = level['pressure_sensor']
    assert lv > 0
    for thr, expect in ((lv * (1 - 1e-9), 1.0), (lv, 0.0)):
        d2, _v, _o = detection.run_case('dbc', 'vfs', 'case1', 1.0, 'ideal', 0, duration=4.0,
                                        monitor_rows={'monitor.sigma1_threshold': thr,
                                                      'monitor.t_start': values[
                                                          'monitor.t_start']})
        assert d2['alarm'].max() == expect, thr


def test_ideal_calibration_reproduces_from_its_seeds():
    rec = system.monitor_calibration('ideal', _source_config() / 'monitor.yaml')
    seeds = rec['calibration_seeds']
    thr, record, _table = detection.calibrate('ideal', seeds[1] - seeds[0] + 1, rec['quantile'],
                                              rec['margin'], controllers=rec['controllers'],
                                              trajectories=rec['trajectories'], workers=1)
    assert thr == rec['thresholds']
    assert record['by_controller'] == rec['by_controller']
    assert record['trip_level_max'] == rec['trip_level_max']


@pytest.mark.parametrize('profile', system.PROFILES)
def test_calibration_reproduces_from_its_trip_levels(profile):
    """Every threshold of config/monitor.yaml from the stored trip levels (quantile, margin,
    floors), and two of the stored runs' trip levels from their seeds."""
    rec = system.monitor_calibration(profile, _source_config() / 'monitor.yaml')
    table = read_levels(profile)
    assert len(table) == rec['runs']
    assert sorted({int(r['seed']) for r in table}) == list(
        range(rec['calibration_seeds'][0], rec['calibration_seeds'][1] + 1))
    levels = detection.levels_from_table(table)
    thr = detection.apply_floors(detection.thresholds_from(levels, rec['quantile'],
                                                           rec['margin']), profile)
    assert thr == rec['thresholds']
    assert detection.thresholds_by_controller(table, rec['quantile'], rec['margin'],
                                              profile) == rec['by_controller']
    assert detection.record_from_table(profile, table, rec) == rec
    applied = system.profile_sections(profile, 3)['fault_monitor']
    assert {k: applied[k] for k in rec['thresholds']} == rec['thresholds']
    for row in (table[0], table[-1]):
        gains = None if row['gains'] == 'default' else row['gains']
        g = gainsets.load(gains, row['controller']) if gains else None
        d, values, _o = detection.run_case(row['controller'], row['trajectory'], 'case1', 1.0,
                                           profile, int(row['seed']), gains=g)
        got = detection.trip_levels(d['t'], d['residuals'], d['kin_raw'], values)
        for name, _r, _c in detection.STATS:
            assert got[name] == float(row[name]), (row, name)


@pytest.mark.parametrize('profile', system.PROFILES)
def test_the_monitor_applies_its_controllers_thresholds(profile):
    """Each calibrated controller's run applies its own thresholds (config/monitor.yaml's
    by_controller, through system.profile_sections), any other controller the pooled ones;
    the calibration gives DBC's noisier force residual a higher threshold than the proposed
    controller's."""
    rec = system.monitor_calibration(profile, _source_config() / 'monitor.yaml')
    sc = get_scenario('vfs', 'case1')
    for ctl in controller_names():
        _n, _ts, values = prepare(ctl, sc, sections=(system.profile_sections(profile, 3),))
        got = applied(values['fault_monitor'])
        want = rec['by_controller'].get(ctl, rec['thresholds'])
        assert {k: got[k] for k in want} == want, ctl
    by = rec['by_controller']
    assert by['dbc']['monitor.sigma1_threshold'] > by['proposed']['monitor.sigma1_threshold']


@pytest.mark.parametrize('profile', ['ideal', 'realistic'])
@pytest.mark.parametrize('trajectory', ['vfs', 'ramp'])
@pytest.mark.parametrize('controller', detection.CAL_CONTROLLERS)
def test_case2_is_detected_and_isolated_as_leakage(controller, trajectory, profile):
    """The README's case (issue 20): case2's leak, each calibrated controller, the profile's
    default gains and thresholds (realistic: a held-out seed): an alarm after the onset,
    named leakage (the competing flow hypotheses, eha_observers.monitor)."""
    gains = gainsets.load(system.DEFAULT_GAINS[profile], controller)
    d, _v, onset = detection.run_case(controller, trajectory, 'case2', 1.0, profile,
                                      detection.HELD_OUT_BASE + 7, duration=14.0, gains=gains)
    t = d['t']
    on = np.nonzero(d['alarm'] > 0.5)[0]
    assert on.size and t[on[0]] >= onset, 'detected, no false alarm'
    assert t[on[0]] - onset < 3.0
    assert fault_names(d['alarm_code'][on[0]])[0] == 'leakage'


@pytest.mark.parametrize('trajectory', registry.HELD_OUT_TRAJECTORIES)
@pytest.mark.parametrize('profile', ['ideal', 'realistic', 'bench'])
def test_no_alarm_on_held_out_trajectories(profile, trajectory):
    """Fault-free runs on multisine and scurve (held-out seeds, each calibrated controller)
    raise no alarm (realistic and bench calibrate on all four trajectories since DBC's force
    residual there crossed thresholds set on vfs and ramp alone; ideal calibrates on vfs and
    ramp only, and BSMCDO's scurve tripped its force check at 6.4 s while the friction
    regressor read the raw, chattering velocity: docs/faults.md)."""
    for i, ctl in enumerate(detection.CAL_CONTROLLERS):
        gains = gainsets.load(system.DEFAULT_GAINS[profile], ctl)
        d, _v, _o = detection.run_case(ctl, trajectory, 'case1', 1.0, profile,
                                       detection.HELD_OUT_BASE + 700 + i, gains=gains)
        assert d['alarm'].max() == 0.0, (ctl, trajectory)


def test_no_alarm_in_fault_free_bench_runs():
    """Held-out seeds, 30 s, the calibrated controllers on vfs and ramp (bench: load,
    friction, valve null bias; the baselines learn them)."""
    for i in range(6):
        ctl = detection.CAL_CONTROLLERS[i % 3]
        d, _v, _o = detection.run_case(ctl, ('vfs', 'ramp')[i % 2], 'case1', 1.0, 'bench',
                                       detection.HELD_OUT_BASE + 900 + i,
                                       gains=gainsets.load('tuned_bench', ctl))
        assert d['alarm'].max() == 0.0, (ctl, i)


def test_ideal_is_deterministic_in_the_seed():
    """Why the ideal validation runs one seed (docs/faults.md section 3)."""
    a, _v, _o = detection.run_case('proposed', 'vfs', 'case1', 1.0, 'ideal', 1, duration=2.0)
    b, _v, _o = detection.run_case('proposed', 'vfs', 'case1', 1.0, 'ideal', 2, duration=2.0)
    assert all(np.array_equal(a[k], b[k]) for k in READ)


def test_eha_sim_scores_the_detection_of_case2_and_none_for_its_twin():
    """eha sim --json's `detection` (twin.detection): case2 (ideal, tuned, DBC, vfs) an alarm
    after the onset with its delay, isolated as leakage; the twin (severity 0) no alarm."""
    from eha_bringup.twin import detection as found
    from eha_bringup.twin import onset, run_with_twin
    g = _tuned('dbc')
    res, paired = run_with_twin('dbc', 'vfs', 'case2', 1.0, g, duration=14.0)
    d = found(res, onset('case2'))
    assert paired['degradation'] >= 1.15
    assert d['isolated'] == 'leakage' and 0.0 < d['detection_delay'] < 3.0
    assert d['t_alarm'] == pytest.approx(onset('case2') + d['detection_delay'], abs=1e-12)
    twin, _p = run_with_twin('dbc', 'vfs', 'case2', 0.0, g, duration=14.0)
    assert found(twin, onset('case2')) == {'t_alarm': None, 'detection_delay': None,
                                           'isolated': None}
