"""The fault monitor block (eha_common.blocks; docs/faults.md section 3): detection, isolation
and estimation from the observers' estimates and the measured state. It only reads: adding
it changes no other block's numbers.

Step k reads the state y_k and, of step k-1, sigma1_hat, sigma2_hat and u. Residuals:

- **flow** (the matched DO): sigma2 = (4 A beta_e / Vc) (q_Le - Cf sqrt|P_L| sign P_L)
  (eq. 5-7, ``eha_plant.dynamics.sigma2``), and a valve fault adds the flow the nominal
  eq. 2 does not see. q = sigma2_hat Vc / (4 A beta_e) [m^3/s] against three regressors
  (P_L and v low-passed, time constant ``monitor.flow_tau``, as the DO's estimate lags):
  phi = -sqrt|P_L| sign P_L (leakage: q = Cf phi), m = -A v (valve LOE: in closed loop the
  controller restores the flow, so the deficit of a valve that delivers rho times the
  commanded flow is (1 - rho) Q_nom(u) = ((1 - rho) / rho) A v; the commanded flow
  Q_nom(u) itself carries the compensation of any flow fault, a leak's too, and cannot
  tell them apart), psi = ks sqrt(Ps - sign(u) P_L) (valve bias: q = b psi).
  *Healthy baseline*: an exponentially weighted least-squares fit of q on (phi, m, psi)
  with the long window ``monitor.baseline_window`` learns what the healthy system shows
  (valve-gain spread, the model mismatch, a valve's null offset); it stops learning while
  a flow check is pending or an alarm is latched. *Innovation* e = q - baseline. *Three
  competing single-fault hypotheses* (generalised likelihood ratio): each regressor's own
  one-parameter EW least-squares fit of e (window ``monitor.window``: running sums of f^2,
  f e), theta_i = S_fe / S_ff, gives cf_hat = theta_phi, rho_hat = 1 / (1 + theta_m),
  bias_hat = theta_psi; the explained sum of squares S_fe^2 / S_ff of each hypothesis
  (largest: smallest residual sum of squares) names the flow fault;
- **kinematic** (position sensor): with a measured velocity (``monitor.v_cutoff`` = 0)
  r = (z_k - z_k-1) / Ts - (v_k + v_k-1) / 2, ~0 for a healthy sensor (z' = v); with the
  velocity differenced from the encoder and low-passed at ``monitor.v_cutoff`` Hz (the
  realistic and bench profiles, realism.v_from_z) r = v_k - v_hat_k, v_hat the same
  filter over the z the monitor receives: exactly 0 while the sensor is healthy, whatever
  the motion. A bias step, a drift or a stuck sensor breaks either. The check reads its
  low-pass (time constant ``monitor.kin_tau``), and r itself for a step (``monitor.kin_spike``);
- **force balance** (the mismatched DO, pressure sensor): sigma1_hat minus its healthy
  baseline, an EW least-squares fit (``monitor.baseline_window``, frozen as above) on
  (1, z - z_mean, tanh(v / FRICTION_V)) (z_mean: an EW mean over the same window): a load,
  a spring and seal friction that the nominal model lacks are learnt, a biased F = A P_L
  (absorbed by the DO into sigma1_hat) is a step.

Alarm: a residual beyond its threshold for ``monitor.persist`` consecutive steps (the
kinematic one: ``monitor.kin_persist`` steps, or one step of r beyond ``monitor.kin_spike``:
a bias step shows in one sample only), after ``monitor.t_start`` (the flow and force checks
after ``monitor.learn_time``: their baselines learn first); latched until the
monitor's ``monitor.reset`` parameter is toggled. A sensor check names its type when it
trips; a flow check starts ``monitor.isolate_window``, after which the flow hypothesis with
the largest explained sum of squares (of those whose estimate has the fault's sign) is
named. ``alarm_code`` keeps the bit of every check that tripped.

One implementation: ``residual_step``, ``check_values`` and ``alarm_step`` are ``@jitable``;
FaultMonitorCore (the node, the Python engine) calls them once a step, and ``run_monitor``
runs them compiled over the arrays a jitted run records (eha_bringup.jit_engine), the same
arithmetic step for step (test/core/test_detection.py).
Thresholds: set per profile from fault-free calibration runs (eha_bringup.detection,
config/monitor.yaml, docs/faults.md section 3); the rows' defaults are the ideal profile's.
"""

import math

import numpy as np
from eha_common.params import COMMON_PARAMS, ParamSpec
from eha_common.registry import FAULT_TYPES
from eha_plant.dynamics import sign
from eha_plant.jit import jitable
from eha_plant.model_params import PLANT_MODEL_PARAMS, plant_parameters
from eha_plant.plant import njit

from eha_common import topics as T

#: the monitor's rows (defaults: the thresholds of docs/faults.md)
MONITOR_ROWS = (
    ParamSpec('monitor.window', 1.0, 'Time constant [s] of the weighted least-squares fit.',
              min=1e-3, max=1e3),
    ParamSpec('monitor.t_start', 1.0, 'No alarm before this sim time [s] (start transient).',
              min=0.0, max=1e6),
    ParamSpec('monitor.learn_time', 3.0, 'The flow and force-balance checks start at this '
              'sim time [s] (their healthy baselines learn first; the kinematic check starts '
              'at monitor.t_start).', min=0.0, max=1e6),
    ParamSpec('monitor.persist', 50, 'Steps a flow or force residual must stay beyond its '
              'threshold.',
              min=1, max=100000),
    ParamSpec('monitor.cf_threshold', 1.5e-10, 'Leakage alarm: cf_hat above this '
              '[m^3/(s Pa^0.5)].', min=0.0, max=1.0),
    ParamSpec('monitor.rho_threshold', 0.05, 'Valve LOE alarm: 1 - rho_hat above this.',
              min=0.0, max=1.0),
    ParamSpec('monitor.bias_threshold', 1e-3, 'Valve bias alarm: |bias_hat| above this [V].',
              min=0.0, max=100.0),
    ParamSpec('monitor.kin_threshold', 5e-4, 'Position sensor alarm: |dz/dt - v| above this '
              '[m/s].', min=0.0, max=100.0),
    ParamSpec('monitor.kin_spike', 1e-2, 'Position sensor alarm at once: |dz/dt - v| above '
              'this in one step [m/s] (a bias step shows in one sample only).',
              min=0.0, max=1e3),
    ParamSpec('monitor.kin_tau', 0.02, 'Time constant [s] of the kinematic residual\'s '
              'low-pass.', min=1e-4, max=10.0),
    ParamSpec('monitor.kin_persist', 10, 'Steps |dz/dt - v| must stay above '
              'monitor.kin_threshold (an abrupt valve fault gives two steps above it).',
              min=1, max=100000),
    ParamSpec('monitor.sigma1_threshold', 30.0, 'Pressure sensor alarm: |sigma1_hat - its '
              'healthy baseline| above this [N].', min=0.0, max=1e9),
    ParamSpec('monitor.isolate_window', 2.0, 'Time [s] from the first flow check that trips '
              '(leakage, valve LOE, valve bias) to the alarm, which names the flow hypothesis '
              'with the largest explained sum of squares then.', min=0.0, max=100.0),
    ParamSpec('monitor.reset', False, 'Toggle to clear a latched alarm.'),
    ParamSpec('monitor.baseline_window', 20.0, 'Time constant [s] of the healthy baselines '
              '(flow, force balance) the residuals are taken against; they stop learning '
              'while a flow check is pending or an alarm is latched.', min=1e-2, max=1e4),
    ParamSpec('monitor.flow_tau', 0.02, 'Time constant [s] of the low-pass on P_L and v in '
              'the flow regressors (the matched DO\'s estimate lags; 0: none).',
              min=0.0, max=10.0),
    ParamSpec('monitor.v_cutoff', 0.0, 'Cut-off [Hz] of the low-pass the measured velocity '
              'is differenced from the encoder with (the profile\'s realism.v_cutoff when '
              'realism.v_from_z); 0: a velocity sensor (trapezoidal kinematic residual).',
              min=0.0, max=1e5),
)
MONITOR_PARAMS = COMMON_PARAMS + PLANT_MODEL_PARAMS + MONITOR_ROWS

_S1 = T.LAYOUTS[T.SIGMA1].index('sigma1_hat')
_S2 = T.LAYOUTS[T.SIGMA2].index('sigma2_hat')
_U = T.LAYOUTS[T.COMMAND].index('u')
#: the residual checks in order (their bits: FaultType.code, 1 << index)
CHECKS = ('leakage', 'valve_loe', 'valve_bias', 'position_sensor', 'pressure_sensor')
assert all(FAULT_TYPES[n].code == 1 << i for i, n in enumerate(CHECKS))
#: the thresholds' rows in the order of the array alarm_step reads
THRESHOLD_ROWS = ('monitor.t_start', 'monitor.persist', 'monitor.cf_threshold',
                  'monitor.rho_threshold', 'monitor.bias_threshold', 'monitor.kin_threshold',
                  'monitor.kin_spike', 'monitor.kin_persist', 'monitor.sigma1_threshold',
                  'monitor.isolate_window', 'monitor.learn_time')
#: the residual state (residual_step): index of each value. CF, RHO, BIAS: the hypotheses'
#: estimates; KIN, KINF: raw and low-passed kinematic residual; Z, V, F, U: y_k-1, u_k-2;
#: HAS: a previous sample; PF, VF: low-passed F and v; VHAT: the velocity model; S1R: the
#: force-balance residual; SEE, SFF0-2, SFE0-2: the hypotheses' running sums; ESS0-2: their
#: explained sums of squares; ZM: the force baseline's mean position
(ST_CF, ST_RHO, ST_BIAS, ST_KIN, ST_KINF, ST_Z, ST_V, ST_F, ST_U, ST_HAS, ST_PF, ST_VF,
 ST_VHAT, ST_S1R, ST_SEE, ST_SFF, _s1, _s2, ST_SFE, _s4, _s5, ST_ESS, _s7, _s8,
 ST_ZM) = range(25)
ST_SIZE = 25
#: check_values: the five checks (CHECKS order), then the three flow hypotheses' explained
#: sums of squares (alarm_step's isolation)
RES_SIZE = 8
#: the alarm state (alarm_step): latched code, isolated check (-1: none), alarm time
#: and the flow checks' pending bits and the time they became pending (-1: none)
AL_CODE, AL_FIRST, AL_T, AL_PEND, AL_PEND_T = range(5)
AL_SIZE = 5
#: [m/s] velocity scale of the force baseline's friction regressor tanh(v / FRICTION_V)
FRICTION_V = 1e-3
#: ridge of the baselines' scaled normal equations: the flow regressors are well excited
#: (light); the force regressors (1, z - z_mean, tanh v) are nearly collinear while the
#: piston holds or moves at one speed, where a light ridge lets the fit extrapolate (with 1,
#: z and 1e-6: a 55 N residual without a fault, BSMCDO on the ideal scurve)
REG_FLOW = 1e-6
REG_FORCE = 1e-3


@jitable
def alarm_state():
    """A cleared alarm state (alarm_step)."""
    al = np.zeros(AL_SIZE)
    al[AL_FIRST] = -1.0
    al[AL_PEND_T] = -1.0
    return al


@jitable
def monitor_state():
    """(st, R, r): a fresh residual state (ST_*) and the two baselines' normal equations
    (R[0], r[0]: flow; R[1], r[1]: force balance)."""
    st = np.zeros(ST_SIZE)
    st[ST_RHO] = 1.0
    return st, np.zeros((2, 3, 3)), np.zeros((2, 3))


def _det3(a00, a01, a02, a10, a11, a12, a20, a21, a22):
    return (a00 * (a11 * a22 - a12 * a21) - a01 * (a10 * a22 - a12 * a20)
            + a02 * (a10 * a21 - a11 * a20))


def _solve(R, r, reg):
    """theta of the normal equations R theta = r (symmetric 3 x 3, upper triangle used):
    scaled to a unit diagonal (the regressors differ by orders of magnitude), ridge ``reg``
    on the scaled matrix, Cramer's rule; zeros before any data."""
    d0 = math.sqrt(R[0, 0]) or 1.0
    d1 = math.sqrt(R[1, 1]) or 1.0
    d2 = math.sqrt(R[2, 2]) or 1.0
    a00 = R[0, 0] / (d0 * d0) + reg
    a01 = R[0, 1] / (d0 * d1)
    a02 = R[0, 2] / (d0 * d2)
    a11 = R[1, 1] / (d1 * d1) + reg
    a12 = R[1, 2] / (d1 * d2)
    a22 = R[2, 2] / (d2 * d2) + reg
    b0, b1, b2 = r[0] / d0, r[1] / d1, r[2] / d2
    det = _det3(a00, a01, a02, a01, a11, a12, a02, a12, a22)
    t0 = _det3(b0, a01, a02, b1, a11, a12, b2, a12, a22) / det / d0
    t1 = _det3(a00, b0, a02, a01, b1, a12, a02, b2, a22) / det / d1
    t2 = _det3(a00, a01, b0, a01, a11, b1, a02, a12, b2) / det / d2
    return t0, t1, t2


def _baseline(R, r, f0, f1, f2, y, lam, learn, reg):
    """The baseline's prediction of y from (f0, f1, f2) by the fit so far (ridge ``reg``,
    _solve), then (``learn``) one EW least-squares update of R (upper triangle), r in place.
    Returns y - prediction."""
    t0, t1, t2 = _solve(R, r, reg)
    e = y - (t0 * f0 + t1 * f1 + t2 * f2)
    if learn:
        f = (f0, f1, f2)
        for i in range(3):
            r[i] = lam * r[i] + y * f[i]
            for j in range(i, 3):
                R[i, j] = lam * R[i, j] + f[i] * f[j]
    return e


_det3 = njit(cache=True)(_det3)
_solve = njit(cache=True)(_solve)
_baseline = njit(cache=True)(_baseline)


@jitable
def residual_step(st, R, r, z, v, F, sigma1_hat, sigma2_hat, u_prev, freeze, K, A, Ps, ks,
                  lam, ts, kin_a, lam_b, flow_a, v_a):
    """One step of the residuals from y_k = (z, v, F), sigma1_hat_k-1, sigma2_hat_k-1 and
    u_k-1, in place in ``st`` (ST_*; the baselines' R, r, monitor_state). The flow
    hypotheses pair sigma2_hat_k-1 with the state of k-1 and u_k-2 (the input behind it);
    ``freeze``: the baselines do not learn (a flow check pending, an alarm latched). The
    kinematic residual [m/s] (ST_KIN) and its first-order low-pass, pole ``kin_a``
    (ST_KINF); v_a > 0: the pole of the velocity filter (monitor.v_cutoff)."""
    learn = not freeze
    if st[ST_HAS] > 0.0:
        st[ST_PF] = flow_a * st[ST_PF] + (1.0 - flow_a) * st[ST_F]
        st[ST_VF] = flow_a * st[ST_VF] + (1.0 - flow_a) * st[ST_V]
        p_l = st[ST_PF] / A
        u2 = st[ST_U]
        f0 = -math.sqrt(abs(p_l)) * sign(p_l)
        f1 = -A * st[ST_VF]
        f2 = ks * math.sqrt(max(Ps - sign(u2) * p_l, 0.0))
        e = _baseline(R[0], r[0], f0, f1, f2, sigma2_hat / K, lam_b, learn, REG_FLOW)
        st[ST_SEE] = lam * st[ST_SEE] + e * e
        fs = (f0, f1, f2)
        for i in range(3):
            fi = fs[i]
            st[ST_SFF + i] = lam * st[ST_SFF + i] + fi * fi
            st[ST_SFE + i] = lam * st[ST_SFE + i] + fi * e
            sff = st[ST_SFF + i]
            st[ST_ESS + i] = st[ST_SFE + i] * st[ST_SFE + i] / sff if sff > 0.0 else 0.0
        th0 = st[ST_SFE] / st[ST_SFF] if st[ST_SFF] > 0.0 else 0.0
        th1 = st[ST_SFE + 1] / st[ST_SFF + 1] if st[ST_SFF + 1] > 0.0 else 0.0
        th2 = st[ST_SFE + 2] / st[ST_SFF + 2] if st[ST_SFF + 2] > 0.0 else 0.0
        st[ST_CF] = th0
        st[ST_RHO] = 1.0 / (1.0 + th1) if th1 > -0.5 else 2.0
        st[ST_BIAS] = th2
        if learn:
            st[ST_ZM] = lam_b * st[ST_ZM] + (1.0 - lam_b) * st[ST_Z]
        st[ST_S1R] = _baseline(R[1], r[1], 1.0, st[ST_Z] - st[ST_ZM],
                               math.tanh(st[ST_V] / FRICTION_V), sigma1_hat, lam_b, learn,
                               REG_FORCE)
        if v_a > 0.0:
            st[ST_VHAT] = v_a * st[ST_VHAT] + (1.0 - v_a) * ((z - st[ST_Z]) / ts)
            kin = v - st[ST_VHAT]
        else:
            kin = (z - st[ST_Z]) / ts - 0.5 * (v + st[ST_V])
        st[ST_KIN] = kin
        st[ST_KINF] = kin_a * st[ST_KINF] + (1.0 - kin_a) * kin
    else:
        st[ST_PF] = F
        st[ST_VF] = v
        st[ST_VHAT] = v
        st[ST_ZM] = z
    st[ST_Z] = z
    st[ST_V] = v
    st[ST_F] = F
    st[ST_U] = u_prev
    st[ST_HAS] = 1.0


@jitable
def check_values(st, out):
    """The five checks' residuals in CHECKS order, each compared with ``> threshold``:
    cf_hat, 1 - rho_hat, |bias_hat|, |low-passed kinematic residual|, |sigma1_hat - its
    baseline|; then the flow hypotheses' explained sums of squares, 0 for an estimate of
    the wrong sign (a negative leak, rho_hat > 1)."""
    out[0] = st[ST_CF]
    out[1] = 1.0 - st[ST_RHO]
    out[2] = abs(st[ST_BIAS])
    out[3] = abs(st[ST_KINF])
    out[4] = abs(st[ST_S1R])
    out[5] = st[ST_ESS] if st[ST_CF] > 0.0 else 0.0
    out[6] = st[ST_ESS + 1] if st[ST_RHO] < 1.0 else 0.0
    out[7] = st[ST_ESS + 2]


@jitable
def frozen(al):
    """Whether the baselines stop learning: a flow check pending or an alarm latched."""
    return al[AL_PEND_T] >= 0.0 or al[AL_CODE] != 0.0


@jitable
def alarm_step(cnt, al, t, res, kin_raw, thr):
    """The alarm logic of one step, in place: ``cnt`` (int, one per check) counts the steps a
    residual ``res`` (check_values) has stayed beyond its threshold (``thr``: the values of
    THRESHOLD_ROWS), ``al`` (AL_*, alarm_state) the latched code, the isolated check and its
    time. A sensor check (position, pressure) raises the alarm when it trips. A flow check
    (leakage, valve LOE, valve bias: collinear in closed loop, so any of them may trip
    first) makes its bit pending; ``monitor.isolate_window`` after the first pending bit the
    alarm is raised with the bit of the flow hypothesis with the largest explained sum of
    squares (res[5:8]) at that step (a sensor check that tripped meanwhile is the isolated
    type; the other flow checks, still beyond, follow)."""
    if t < thr[0]:
        return
    for i in range(5):
        thr_i = thr[2 + i] if i < 4 else thr[8]
        if i != 3 and t < thr[10]:
            continue
        need = thr[1]
        beyond = res[i] > thr_i
        if i == 3:
            need = thr[7]
            if abs(kin_raw) > thr[6]:   # the step test: one sample of r beyond kin_spike
                beyond = True
                need = 1.0
        if beyond:
            cnt[i] += 1
        else:
            cnt[i] = 0
        bit = 1 << i
        code = int(al[AL_CODE])
        if i == 4 and 0.0 <= al[AL_PEND_T] < t:
            # a flow check pending since an earlier step: the force residual's excursion
            # is the flow fault's transient (a valve fault trips the flow checks first, a
            # pressure-sensor step the force check); the flow decision names the type, and
            # the force check adds its bit after it if it is still beyond
            continue
        if cnt[i] >= need and not code & bit:
            if i < 3:
                pend = int(al[AL_PEND])
                if not pend & bit:
                    al[AL_PEND] = float(pend | bit)
                    if al[AL_PEND_T] < 0.0:
                        al[AL_PEND_T] = t
                continue
            al[AL_CODE] = float(code | bit)
            if al[AL_FIRST] < 0.0:
                al[AL_FIRST] = float(i)
                al[AL_T] = t
    # the flow decision: only the named bit (the lowest bit of alarm_code at the alarm is
    # the isolated type, eha_analysis.faults); never in the step a sensor check raised it
    if al[AL_PEND_T] >= 0.0 and t - al[AL_PEND_T] >= thr[9] - 1e-9 and not (
            al[AL_FIRST] >= 0.0 and al[AL_T] == t):
        # confirmation: only a hypothesis whose estimate is still beyond its threshold
        # may be named; none (a transient excursion, e.g. a held-out trajectory's fast
        # move): the pending state is dropped and the baselines learn again
        best, score = -1, -1.0
        for i in range(3):
            if res[i] > thr[2 + i] and res[5 + i] > score:
                best, score = i, res[5 + i]
        al[AL_PEND] = 0.0
        al[AL_PEND_T] = -1.0
        if best < 0:
            return
        al[AL_CODE] = float(int(al[AL_CODE]) | 1 << best)
        if al[AL_FIRST] < 0.0:
            al[AL_FIRST] = float(best)
            al[AL_T] = t


def monitor_constants(values, ts):
    """(K, A, Ps, ks, lam, ts, kin_a, lam_b, flow_a, v_a) of residual_step from a monitor's
    parameter values (its nominal plant model: the plant.* rows it resolves)."""
    p = plant_parameters(values)
    tau = values['monitor.flow_tau']
    fc = values['monitor.v_cutoff']
    return (4.0 * p.A * p.beta_e / p.Vc, p.A, p.Ps, p.ks,
            math.exp(-ts / values['monitor.window']), float(ts),
            math.exp(-ts / values['monitor.kin_tau']),
            math.exp(-ts / values['monitor.baseline_window']),
            math.exp(-ts / tau) if tau > 0.0 else 0.0,
            math.exp(-2.0 * math.pi * fc * ts) if fc > 0.0 else 0.0)


def thresholds(values):
    """The THRESHOLD_ROWS values as the float array alarm_step reads."""
    return np.array([float(values[name]) for name in THRESHOLD_ROWS])


def _pass(t, z, v, F, s1, s2, u, K, A, Ps, ks, lam, ts, kin_a, lam_b, flow_a, v_a, thr,
          res_out, kin_out, est_out, alarm_out, code_out):
    """The monitor over a whole run: z, v, F the measured state y_k; s1, s2, u the
    estimates and command of step k (the monitor of step k reads those of k-1). Fills
    res_out (n, RES_SIZE: check_values), kin_out (raw kinematic residual), est_out (n, 4:
    cf_hat, rho_hat, bias_hat, low-passed kinematic residual), alarm_out and code_out (the
    published alarm and alarm_code)."""
    st, R, r = monitor_state()
    cnt = np.zeros(5, dtype=np.int64)
    al = alarm_state()
    res = np.zeros(RES_SIZE)
    s1p = s2p = up = 0.0
    for k in range(t.shape[0]):
        residual_step(st, R, r, z[k], v[k], F[k], s1p, s2p, up, frozen(al), K, A, Ps, ks,
                      lam, ts, kin_a, lam_b, flow_a, v_a)
        check_values(st, res)
        alarm_step(cnt, al, t[k], res, st[ST_KIN], thr)
        res_out[k, :] = res
        kin_out[k] = st[ST_KIN]
        est_out[k, 0] = st[ST_CF]
        est_out[k, 1] = st[ST_RHO]
        est_out[k, 2] = st[ST_BIAS]
        est_out[k, 3] = st[ST_KINF]
        alarm_out[k] = 1.0 if al[AL_CODE] != 0.0 else 0.0
        code_out[k] = al[AL_CODE]
        s1p, s2p, up = s1[k], s2[k], u[k]
    return al[AL_FIRST], al[AL_T]


_pass = njit(cache=True)(_pass)


def _alarms(t, res, kin, thr, alarm_out, code_out):
    """alarm_step over recorded residuals (res, kin of _pass) with other thresholds: the
    threshold studies of eha detect without re-running the fit. Exact for the sensor
    checks; for the flow checks only while no flow check is pending (the baselines freeze
    then, so the recorded residuals after it belong to the thresholds they ran with)."""
    cnt = np.zeros(5, dtype=np.int64)
    al = alarm_state()
    for k in range(t.shape[0]):
        alarm_step(cnt, al, t[k], res[k], kin[k], thr)
        alarm_out[k] = 1.0 if al[AL_CODE] != 0.0 else 0.0
        code_out[k] = al[AL_CODE]
    return al[AL_FIRST], al[AL_T]


_alarms = njit(cache=True)(_alarms)


def run_monitor(values, ts, t, z, v, F, sigma1_hat, sigma2_hat, u):
    """The monitor (parameter values ``values``) over recorded arrays of one run (jitted;
    step for step the arithmetic of FaultMonitorCore): {name: array} of /eha/monitor/alarm
    (alarm, alarm_code, cf_hat, rho_hat, bias_hat, kin_residual), plus ``residuals`` (n,
    RES_SIZE, check_values) and ``kin_raw``."""
    n = len(t)
    arrs = [np.ascontiguousarray(a, dtype=float) for a in (t, z, v, F, sigma1_hat,
                                                            sigma2_hat, u)]
    res, kin, est = np.empty((n, RES_SIZE)), np.empty(n), np.empty((n, 4))
    alarm, code = np.empty(n), np.empty(n)
    _pass(*arrs, *monitor_constants(values, ts), thresholds(values), res, kin, est, alarm,
          code)
    return {'alarm': alarm, 'alarm_code': code, 'cf_hat': est[:, 0], 'rho_hat': est[:, 1],
            'bias_hat': est[:, 2], 'kin_residual': est[:, 3],
            'residuals': res, 'kin_raw': kin}


class FaultMonitorCore:
    def __init__(self, values, ts):
        self.ts = float(ts)
        self.st, self.R, self.r = monitor_state()
        self.res = np.zeros(RES_SIZE)
        #: messages for the node's log (the alarm when it fires; eha_common.sampled_node)
        self.events = []
        self._clear()
        self.apply(values)

    def _clear(self):
        self.cnt = np.zeros(5, dtype=np.int64)
        self.al = alarm_state()

    def apply(self, values):
        self.v = dict(values)
        self.consts = monitor_constants(values, self.ts)
        self.thr = thresholds(values)
        if getattr(self, '_reset', values['monitor.reset']) != values['monitor.reset']:
            self._clear()
        self._reset = values['monitor.reset']

    @property
    def code(self):
        return int(self.al[AL_CODE])

    @property
    def first(self):
        """The isolated type (None: no alarm)."""
        return CHECKS[int(self.al[AL_FIRST])] if self.al[AL_FIRST] >= 0.0 else None

    @property
    def t_alarm(self):
        return float(self.al[AL_T]) if self.al[AL_FIRST] >= 0.0 else None

    @property
    def est(self):
        return float(self.st[ST_CF]), float(self.st[ST_RHO]), float(self.st[ST_BIAS])

    @property
    def kin(self):
        return float(self.st[ST_KINF])

    def compute(self, k, t, state, prev):
        residual_step(self.st, self.R, self.r, float(state[0]), float(state[1]),
                      float(state[2]), float(prev['sigma1'][_S1]), float(prev['sigma2'][_S2]),
                      float(prev['command'][_U]), frozen(self.al), *self.consts)
        check_values(self.st, self.res)
        raised = self.al[AL_FIRST] >= 0.0
        alarm_step(self.cnt, self.al, float(t), self.res, float(self.st[ST_KIN]), self.thr)
        if not raised and self.al[AL_FIRST] >= 0.0:
            self.events.append(f'fault alarm: {self.first} at t = {self.t_alarm:.3f} s '
                               f'(step {k}, alarm_code {self.code})')
        cf_hat, rho_hat, bias_hat = self.est
        return {T.ALARM: (1.0 if self.code else 0.0, float(self.code), cf_hat, rho_hat,
                          bias_hat, self.kin)}

    def diagnostics(self):
        """(level 0/1/2, message, {key: value}) for /diagnostics (eha_common.sampled_node)."""
        cf_hat, rho_hat, bias_hat = self.est
        values = {'alarm': str(bool(self.code)), 'alarm_code': str(self.code),
                  'detected': ','.join(n for i, n in enumerate(CHECKS) if self.code & 1 << i),
                  'isolated': self.first or '', 't_alarm': '' if self.t_alarm is None
                  else f'{self.t_alarm:.3f}', 'cf_hat': f'{cf_hat:.6g}',
                  'rho_hat': f'{rho_hat:.6g}', 'bias_hat': f'{bias_hat:.6g}',
                  'kin_residual': f'{self.kin:.6g}'}
        if not self.code:
            return 0, 'no fault', values
        return 2, f'fault: {self.first} (t = {self.t_alarm:.3f} s)', values
