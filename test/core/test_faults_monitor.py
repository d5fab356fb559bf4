"""The fault monitor on engine runs (the ideal profile's calibrated thresholds, docs/faults.md
section 3) and the fault scoring (eha_analysis.faults) on hand-made series."""

import numpy as np
import pytest
from eha_analysis.faults import fault_scores
from eha_bringup.engine import run_in_process
from eha_bringup.scenarios import get_scenario

from eha_bringup import gainsets, system
from eha_common import registry

ONSET = 2.0
#: onset of the faults the baseline checks see (flow, force balance): after
#: monitor.learn_time (3 s), when their healthy baselines have learnt
LATE = 5.0


def _run(controller='proposed', trajectory='vfs', duration=3.0, gains=None, **plant):
    sc = get_scenario(trajectory, 'case1')
    return run_in_process(controller, sc, gains, duration=duration,
                          sections=(system.profile_sections('ideal'), {'plant': plant})).data


#: every built-in controller x trajectory; pidff and adrc (merged after the calibration) too:
#: with the calibrated thresholds their ramp runs no longer false-alarm (docs/faults.md)
_NO_FAULT_RUNS = [(t, c.name) for t in registry.TRAJECTORIES
                  for c in registry.BUILTIN_CONTROLLERS]


@pytest.mark.parametrize('trajectory, controller', _NO_FAULT_RUNS)
def test_no_alarm_without_a_fault(controller, trajectory):
    d = _run(controller, trajectory, duration=8.0)
    assert d['alarm'].max() == 0.0 and d['alarm_code'].max() == 0.0
    assert d['fault_code'].max() == 0.0


#: (plant rows, the type the monitor must name first, the delay it must beat [s])
KNOWN = {
    'position bias 1 mm': ({'faults.position_sensor.t0': ONSET}, 'position_sensor', 0.002),
    'position drift 1 mm/s': ({'faults.position_sensor.t0': ONSET,
                               'faults.position_sensor.mode': 'drift'}, 'position_sensor', 0.05),
    'position stuck': ({'faults.position_sensor.t0': ONSET,
                        'faults.position_sensor.mode': 'stuck'}, 'position_sensor', 0.05),
    'pressure bias 1 bar': ({'faults.pressure_sensor.t0': LATE}, 'pressure_sensor', 0.1),
    # the flow checks name the type monitor.isolate_window (2 s) after the first trips; an
    # abrupt 0.2 V bias trips the ideal profile's trapezoidal kinematic residual within them
    # (the valve's acceleration step: named position_sensor, docs/faults.md)
    'valve bias 0.2 V': ({'faults.valve_bias.t0': LATE, 'faults.valve_bias.bias': 0.2},
                         None, 3.0),
    # these two with the profile's default (tuned) gains; under the Section 4.1 gains (u RMS
    # 0.08 V) both are named valve_bias (docs/faults.md)
    'valve LOE rho 0.7': ({'faults.valve_loe.t0': LATE, 'faults.valve_loe.rho': 0.7,
                           'gains': 'tuned'}, 'valve_loe', 4.0),
    'leakage Cf0 3.5e-8': ({'fault.t0': LATE, 'fault.cf0': 3.5e-8, 'gains': 'tuned'},
                           'leakage', 3.0),
}


@pytest.mark.parametrize('case', KNOWN)
def test_detection_on_a_known_case(case):
    plant, first, within = KNOWN[case]
    plant = dict(plant)
    gains = plant.pop('gains', None)
    onset = next(v for k, v in plant.items() if k.endswith('t0'))
    d = _run(duration=onset + within + 0.5,
             gains=gainsets.load(gains, 'proposed') if gains else None, **plant)
    t = d['t']
    assert d['alarm'][t < onset].max() == 0.0, 'no alarm before the onset'
    on = np.nonzero(d['alarm'] > 0.5)[0]
    assert on.size, 'detected'
    delay = t[on[0]] - onset
    assert 0.0 <= delay <= within, delay
    if first is not None:
        assert registry.fault_names(d['alarm_code'][on[0]])[0] == first


def test_cf_hat_follows_the_leakage():
    d = _run(duration=6.0, **{'fault.t0': ONSET, 'fault.cf0': 3.5e-10})
    late = d['t'] >= 5.0
    # within a factor 2 of the truth (the q_Le disturbance is the estimate's noise)
    assert 0.5 * 3.5e-10 < np.mean(d['cf_hat'][late]) < 2.0 * 3.5e-10


def _series(n=6000, ts=1e-3, t_fault=3.0, t_alarm=3.25, false_at=None):
    t = np.arange(n) * ts
    active = (t >= t_fault).astype(float)
    code = active * registry.FAULT_TYPES['valve_bias'].code
    alarm = (t >= t_alarm).astype(float)
    if false_at is not None:
        alarm = (t >= false_at).astype(float)
    acode = alarm * registry.FAULT_TYPES['valve_bias'].code
    e = 1e-5 * np.sin(10 * t)
    bump = (t >= t_fault) & (t < t_fault + 0.5)
    e = e + np.where(bump, 1e-3, 0.0)
    return t, {'fault_active': active, 'fault_code': code, 'cf': 0 * t}, \
        {'alarm': alarm, 'alarm_code': acode, 'cf_hat': 0 * t}, e


def test_scores_detection_delay_isolation_and_recovery():
    t, truth, alarm, e = _series()
    s = fault_scores(t, truth, alarm, e)
    assert s['t_fault'] == pytest.approx(3.0) and s['t_alarm'] == pytest.approx(3.25)
    assert s['detection_delay'] == pytest.approx(0.25, abs=1e-9)
    assert not s['false_alarm'] and s['isolated'] == 'valve_bias' and s['isolated_correctly']
    assert s['fault_types'] == ['valve_bias']
    # no twin given: no paired scores, one line says so (eha_analysis.paired)
    assert s['paired'] is None and 'no fault-free twin' in s['paired_note']
    # with the twin (e without the bump): the moving RMS (0.1 s) of the 0.5 s bump is back in
    # the band 0.1 s after it
    s = fault_scores(t, truth, alarm, e, e_twin=1e-5 * np.sin(10 * t))
    assert s['paired']['recovery_time'] == pytest.approx(0.5 + 0.099, abs=2e-3)
    assert s['post_fault']['emax'] > 0.9 and s['pre_fault']['emax'] < 0.011


def test_scores_false_alarm_and_no_recovery():
    t, truth, alarm, e = _series(false_at=1.5)
    s = fault_scores(t, truth, alarm, e)
    assert s['false_alarm'] and s['false_alarm_time'] == pytest.approx(1.5)
    assert s['detection_delay'] is None
    e2 = e + np.where(t >= 3.0, 1e-3, 0.0)
    s = fault_scores(t, truth, alarm, e2, e_twin=1e-5 * np.sin(10 * t))
    assert s['paired']['recovery_time'] is None and not s['paired']['recovered']
    # a fault-free run with a monitor: any alarm is false
    free = {'fault_active': 0 * t, 'fault_code': 0 * t, 'cf': 0 * t}
    s = fault_scores(t, free, alarm, e)
    assert s['false_alarm'] and s['t_fault'] is None and s['fault_types'] == []
