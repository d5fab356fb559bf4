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
       'monitor.learn_time': 3.0, 'monitor.cmd_ratio': 1.25}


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
             'ess_loe': 6, 'ess_bias': 7, 'loe_cmd': 8, 'ess_cmd': 9}[name]] = v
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


def test_the_commanded_flow_hypothesis_names_valve_loe_only_by_its_ratio():
    """Valve bias wins among the three hypotheses; the commanded-flow LOE hypothesis (its
    1 - rho beyond the LOE threshold) names valve_loe when it explains more than
    monitor.cmd_ratio times the winner's sum of squares, not at or below it, nor with its
    1 - rho below the threshold, nor with the rule off (cmd_ratio 0); where leakage wins it
    does not arbitrate (a leak's flow is the valve's when the piston stands still)."""
    ratio = THR['monitor.cmd_ratio']
    cases = ((ratio * 1.01, 0.5, ratio, 0.5, 'valve_loe'),
             (ratio, 0.5, ratio, 0.5, 'valve_bias'),
             (ratio * 0.9, 0.5, ratio, 0.5, 'valve_bias'),
             (2.0, 0.01, ratio, 0.5, 'valve_bias'), (2.0, 0.5, 0.0, 0.5, 'valve_bias'),
             (3.0, 0.5, ratio, 1.5, 'leakage'))
    for ess_cmd, loe_cmd, cmd_ratio, ess_cf, want in cases:
        THR['monitor.cmd_ratio'] = cmd_ratio
        try:
            al, t_on = _run(lambda t, e=ess_cmd, q=loe_cmd, c=ess_cf: _res(
                cf=2e-9, bias=0.01, ess_bias=1.0, ess_cf=c, loe_cmd=q, ess_cmd=e)
                if t >= 4.0 else _res())
        finally:
            THR['monitor.cmd_ratio'] = ratio
        assert CHECKS[int(al[AL_FIRST])] == want, (ess_cmd, loe_cmd, cmd_ratio, ess_cf)
        assert abs(t_on - (4.0 + 49 * TS + 2.0)) < 1e-9


def _dead_valve_monitor(cmd_ratio):
    """The monitor (residual_step, check_values, alarm_step: run_monitor) on a valve that
    delivers rho = 0.01 of its commanded flow from t = 5 s: the piston stands still (v = 0),
    P_L = -2 MPa (the leak hypothesis' cf_hat < 0: excluded), the controller's
    u = 1 + 0.9 sin(2 pi 2 t) V stays positive, and the DO's estimate is the deficit,
    sigma2_hat = K (-(1 - rho) Q_nom(u)) (eq. 2, 7): the commanded-flow hypothesis explains
    mean(u^2) / mean(u)^2 ~ 1.4 times the bias'. Returns the isolated check (None: no
    alarm)."""
    from eha_bringup.engine import prepare
    from eha_bringup.scenarios import get_scenario
    from eha_observers.monitor import monitor_constants, run_monitor

    from eha_bringup import system
    _n, ts, values = prepare('proposed', get_scenario('vfs', 'case1'),
                             sections=(system.profile_sections('ideal'),))
    mon = {**values['fault_monitor'], 'monitor.cmd_ratio': cmd_ratio}
    K, A, Ps, ks = monitor_constants(mon, ts)[:4]
    t = np.arange(0.0, 9.0, ts)
    u = 1.0 + 0.9 * np.sin(2.0 * np.pi * 2.0 * t)
    p_l = -2e6
    F = np.full_like(t, A * p_l)
    q_nom = ks * u * np.sqrt(Ps - np.sign(u) * p_l)
    deficit = np.where(t >= 5.0, -(1.0 - 0.01) * np.roll(q_nom, 1), 0.0)
    out = run_monitor(mon, ts, t, np.zeros_like(t), np.zeros_like(t), F, np.zeros_like(t),
                      K * deficit, u)
    code = out['alarm_code']
    on = np.nonzero(code)[0]
    if not on.size:
        return None
    first = int(code[on[0]])
    return CHECKS[(first & -first).bit_length() - 1]


def test_a_dead_valve_that_stops_the_piston_is_named_valve_loe():
    """rho = 0.01, the piston stopped: the LOE regressor -A v has nothing to fit and the three
    hypotheses name a bias (the rule off); the commanded-flow hypothesis names valve_loe."""
    assert _dead_valve_monitor(0.0) == 'valve_bias'
    assert _dead_valve_monitor(1.25) == 'valve_loe'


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
