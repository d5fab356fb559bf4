"""The fault monitor's decision rule (eha_observers.monitor_alarm.alarm_step) on synthetic
residuals: the flow decision's confirmation, the force check deferred while a flow check is
pending, the kinematic step test (docs/faults.md section 3)."""

import numpy as np
from eha_observers.monitor_alarm import (
    AL_CODE,
    AL_FIRST,
    AL_PEND_T,
    CHECKS,
    THRESHOLD_ROWS,
    alarm_state,
    alarm_step,
)
from eha_observers.monitor_residuals import RES_SIZE

TS = 1e-3
THR = {'monitor.t_start': 1.0, 'monitor.persist': 50, 'monitor.cf_threshold': 1e-9,
       'monitor.rho_threshold': 0.02, 'monitor.bias_threshold': 0.005,
       'monitor.kin_threshold': 5e-4, 'monitor.kin_spike': 5e-4, 'monitor.kin_persist': 10,
       'monitor.sigma1_threshold': 15.0, 'monitor.isolate_window': 2.0,
       'monitor.learn_time': 3.0}


def _run(res_of, t_end=8.0, kin_of=None):
    """alarm_step over t = 0 .. t_end with res_of(t) -> residual vector (RES_SIZE) and
    kin_of(t) -> raw kinematic residual; returns the final alarm state and the step (t) at
    which the alarm was first raised (None: never)."""
    thr = np.array([float(THR[r]) for r in THRESHOLD_ROWS])
    cnt = np.zeros(5, dtype=np.int64)
    al = alarm_state()
    t_on = None
    for k in range(int(round(t_end / TS)) + 1):
        t = k * TS
        alarm_step(cnt, al, t, res_of(t), kin_of(t) if kin_of else 0.0, thr)
        if t_on is None and al[AL_CODE] != 0.0:
            t_on = t
    return al, t_on


def _res(**values):
    out = np.zeros(RES_SIZE)
    for name, v in values.items():
        out[{'cf': 0, 'loe': 1, 'bias': 2, 'kin': 3, 'force': 4, 'ess_cf': 5,
             'ess_loe': 6, 'ess_bias': 7}[name]] = v
    return out


def test_a_flow_trip_that_is_gone_at_the_decision_raises_no_alarm():
    """1 - rho_hat beyond its threshold for 0.3 s (a held-out trajectory's fast move), then
    back: pending, no alarm at the window's end, and the pending state is dropped."""
    al, t_on = _run(lambda t: _res(loe=0.03 if 4.0 <= t < 4.3 else 0.0, ess_loe=1.0,
                                   ess_bias=2.0))
    assert t_on is None
    assert al[AL_PEND_T] < 0.0 and al[AL_CODE] == 0.0


def test_the_decision_names_only_a_hypothesis_beyond_its_threshold():
    """LOE beyond its threshold, bias below its own but with the larger explained sum of
    squares: the alarm names valve_loe, isolate_window after the trip."""
    al, t_on = _run(lambda t: _res(loe=0.05, bias=0.001, ess_loe=1.0, ess_bias=5.0)
                    if t >= 4.0 else _res())
    assert CHECKS[int(al[AL_FIRST])] == 'valve_loe'
    assert abs(t_on - (4.0 + 49 * TS + 2.0)) < 1e-9
    # both beyond: the larger explained sum of squares
    al, _t = _run(lambda t: _res(loe=0.05, bias=0.01, ess_loe=1.0, ess_bias=5.0)
                  if t >= 4.0 else _res())
    assert CHECKS[int(al[AL_FIRST])] == 'valve_bias'


def test_the_force_check_waits_for_a_pending_flow_decision():
    """A valve fault: the flow check trips first, the force residual follows 0.2 s later:
    the alarm is the flow decision's (valve_bias), the force bit after it."""
    def res(t):
        if t < 4.0:
            return _res()
        return _res(bias=0.05, ess_bias=1.0, force=30.0 if t >= 4.2 else 0.0)
    al, t_on = _run(res)
    assert CHECKS[int(al[AL_FIRST])] == 'valve_bias'
    assert abs(t_on - (4.0 + 49 * TS + 2.0)) < 1e-9
    assert int(al[AL_CODE]) == (1 << 2) | (1 << 4)


def test_a_force_step_before_any_flow_trip_names_the_pressure_sensor():
    """A pressure-sensor step: the force check trips first (persist steps), the flow checks
    later: named pressure_sensor at once."""
    def res(t):
        if t < 4.0:
            return _res()
        return _res(force=30.0, bias=0.05 if t >= 4.5 else 0.0, ess_bias=1.0)
    al, t_on = _run(res)
    assert CHECKS[int(al[AL_FIRST])] == 'pressure_sensor'
    assert abs(t_on - (4.0 + 49 * TS)) < 1e-9


def test_one_sample_beyond_kin_spike_trips_the_position_check():
    """The step test alone (the low-passed residual stays below kin_threshold): one sample of
    r beyond monitor.kin_spike raises the alarm in that sample; at the threshold it does not
    (the trip level of the step test is max |r|, eha_bringup.detection.trip_levels)."""
    spike = THR['monitor.kin_spike']
    for r, expect in ((spike * (1 + 1e-9), 5.0), (spike, None)):
        al, t_on = _run(lambda t: _res(kin=1e-5),
                        kin_of=lambda t, r=r: r if abs(t - 5.0) < TS / 2 else 0.0)
        assert t_on == expect or (expect is not None and abs(t_on - expect) < 1e-9), r
        if expect is not None:
            assert CHECKS[int(al[AL_FIRST])] == 'position_sensor'
