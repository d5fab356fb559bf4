"""The fault monitor block (eha_common.blocks; docs/faults.md section 3): detection, isolation
and estimation from the observers' estimates and the measured state. It only reads: adding
it changes no other block's numbers.

Step k reads the state y_k and, of step k-1, sigma1_hat, sigma2_hat and u. The residuals
(flow with its three fault hypotheses, kinematic, force balance) are
eha_observers.monitor_residuals, the decision rule (persistence, the flow isolation window,
the latched alarm) eha_observers.monitor_alarm. One implementation: ``residual_step``,
``check_values`` and ``alarm_step`` are ``@jitable``; FaultMonitorCore (the node, the Python
engine) calls them once a step, and ``run_monitor`` runs them compiled over the arrays a
jitted run records (eha_bringup.jit_engine), the same arithmetic step for step
(test/core/test_detection.py).

Thresholds: set per profile from fault-free calibration runs (eha_bringup.detection,
config/monitor.yaml, docs/faults.md section 3), pooled over the calibration's controllers
(``monitor.<threshold>``) and, where calibrated, per controller
(``monitor.<controller>.<threshold>``, the ``controller`` row: every node's); the rows'
defaults are what a node started without a profile uses.
"""

import math
from collections.abc import Mapping
from typing import Any, cast

import numpy as np
import numpy.typing as npt
from eha_common.params import COMMON_PARAMS
from eha_plant.model_params import PLANT_MODEL_PARAMS, plant_parameters

from eha_common import topics as T
from eha_observers.monitor_alarm import (
    AL_CODE,
    AL_FIRST,
    AL_T,
    CHECKS,
    THRESHOLD_ROWS,
    alarm_state,
    alarm_step,
    frozen,
)
from eha_observers.monitor_residuals import (
    RES_SIZE,
    ST_BIAS,
    ST_CF,
    ST_KIN,
    ST_KINF,
    ST_RHO,
    check_values,
    compiled,
    monitor_state,
    residual_step,
)
from eha_observers.monitor_rows import (
    CALIBRATED_ROWS,
    CONTROLLER_ROWS,
    MONITOR_ROWS,
    controller_row,
)

FloatArray = npt.NDArray[np.float64]

MONITOR_PARAMS = COMMON_PARAMS + PLANT_MODEL_PARAMS + MONITOR_ROWS + CONTROLLER_ROWS

_S1 = T.LAYOUTS[T.SIGMA1].index('sigma1_hat')
_S2 = T.LAYOUTS[T.SIGMA2].index('sigma2_hat')
_U = T.LAYOUTS[T.COMMAND].index('u')

MonitorConstants = tuple[float, float, float, float, float, float, float, float, float, float]


def monitor_constants(values: Mapping[str, Any], ts: float) -> MonitorConstants:
    """(K, A, Ps, ks, lam, ts, kin_a, lam_b, flow_a, v_a) of residual_step from a monitor's
    parameter values (its nominal plant model: the plant.* rows it resolves): K = 4 A beta_e
    / Vc (eq. 7: sigma2 = K q, q [m^3/s]), the forgetting factors exp(-Ts / window) and the
    low-pass poles (Ts [s])."""
    p = cast(Any, plant_parameters)(values)
    tau = values['monitor.flow_tau']
    fc = values['monitor.v_cutoff']
    return (4.0 * p.A * p.beta_e / p.Vc, p.A, p.Ps, p.ks,
            math.exp(-ts / values['monitor.window']), float(ts),
            math.exp(-ts / values['monitor.kin_tau']),
            math.exp(-ts / values['monitor.baseline_window']),
            math.exp(-ts / tau) if tau > 0.0 else 0.0,
            math.exp(-2.0 * math.pi * fc * ts) if fc > 0.0 else 0.0)


def applied(values: Mapping[str, Any]) -> dict[str, float]:
    """{THRESHOLD_ROWS name: value} the monitor applies: the controller's calibrated row
    (monitor.<controller>.<threshold>) where it is set (>= 0), the pooled row otherwise."""
    out = {}
    for name in THRESHOLD_ROWS:
        value = float(values[name])
        if name in CALIBRATED_ROWS:
            own = values.get(controller_row(str(values.get('controller', '')), name))
            if own is not None and float(own) >= 0.0:
                value = float(own)
        out[name] = value
    return out


def thresholds(values: Mapping[str, Any]) -> FloatArray:
    """The THRESHOLD_ROWS values the monitor applies (:func:`applied`) as the float array
    alarm_step reads."""
    a = applied(values)
    return np.array([a[name] for name in THRESHOLD_ROWS])


def _pass(t: FloatArray, z: FloatArray, v: FloatArray, F: FloatArray, s1: FloatArray,
          s2: FloatArray, u: FloatArray, K: float, A: float, Ps: float, ks: float,
          lam: float, ts: float, kin_a: float, lam_b: float, flow_a: float, v_a: float,
          thr: FloatArray, res_out: FloatArray, kin_out: FloatArray, est_out: FloatArray,
          alarm_out: FloatArray, code_out: FloatArray) -> tuple[float, float]:
    """The monitor over a whole run: z [m], v [m/s], F [N] the measured state y_k; s1, s2, u
    the estimates and command of step k (the monitor of step k reads those of k-1). Fills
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


_pass = compiled(_pass)


def _alarms(t: FloatArray, res: FloatArray, kin: FloatArray, thr: FloatArray,
            alarm_out: FloatArray, code_out: FloatArray) -> tuple[float, float]:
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


_alarms = compiled(_alarms)


def alarms_over(t: FloatArray, res: FloatArray, kin: FloatArray,
                thr: FloatArray) -> tuple[int | None, float | None]:
    """(isolated check index or None, alarm time [s] or None) of alarm_step over recorded
    residuals (_alarms) with thresholds ``thr`` (THRESHOLD_ROWS order)."""
    n = len(t)
    a, c = np.empty(n), np.empty(n)
    first, t_alarm = _alarms(t, res, kin, thr, a, c)
    return (int(first), float(t_alarm)) if first >= 0 else (None, None)


def run_monitor(values: Mapping[str, Any], ts: float, t: FloatArray, z: FloatArray,
                v: FloatArray, F: FloatArray, sigma1_hat: FloatArray, sigma2_hat: FloatArray,
                u: FloatArray) -> dict[str, FloatArray]:
    """The monitor (parameter values ``values``) over recorded arrays of one run (jitted;
    step for step the arithmetic of FaultMonitorCore): {name: array} of /eha/monitor/alarm
    (alarm, alarm_code, cf_hat, rho_hat, bias_hat, kin_residual), plus ``residuals`` (n,
    RES_SIZE, check_values) and ``kin_raw``."""
    n = len(t)
    t_, z_, v_, F_, s1, s2, u_ = (np.ascontiguousarray(a, dtype=float) for a in (
        t, z, v, F, sigma1_hat, sigma2_hat, u))
    res, kin, est = np.empty((n, RES_SIZE)), np.empty(n), np.empty((n, 4))
    alarm, code = np.empty(n), np.empty(n)
    _pass(t_, z_, v_, F_, s1, s2, u_, *monitor_constants(values, ts), thresholds(values), res,
          kin, est, alarm, code)
    return {'alarm': alarm, 'alarm_code': code, 'cf_hat': est[:, 0], 'rho_hat': est[:, 1],
            'bias_hat': est[:, 2], 'kin_residual': est[:, 3],
            'residuals': res, 'kin_raw': kin}


class FaultMonitorCore:
    """The monitor block's core (eha_common.blocks): one residual_step, check_values and
    alarm_step per step; the node publishes its outputs and /diagnostics."""

    def __init__(self, values: Mapping[str, Any], ts: float) -> None:
        self.ts = float(ts)
        self.st, self.R, self.r = monitor_state()
        self.res = np.zeros(RES_SIZE)
        #: messages for the node's log (the alarm when it fires; eha_common.sampled_node)
        self.events: list[str] = []
        self._clear()
        self.apply(values)

    def _clear(self) -> None:
        self.cnt = np.zeros(5, dtype=np.int64)
        self.al = alarm_state()

    def apply(self, values: Mapping[str, Any]) -> None:
        self.v = dict(values)
        self.consts = monitor_constants(values, self.ts)
        self.thr = thresholds(values)
        if getattr(self, '_reset', values['monitor.reset']) != values['monitor.reset']:
            self._clear()
        self._reset = values['monitor.reset']

    @property
    def code(self) -> int:
        return int(self.al[AL_CODE])

    @property
    def first(self) -> str | None:
        """The isolated type (None: no alarm)."""
        return CHECKS[int(self.al[AL_FIRST])] if self.al[AL_FIRST] >= 0.0 else None

    @property
    def t_alarm(self) -> float | None:
        return float(self.al[AL_T]) if self.al[AL_FIRST] >= 0.0 else None

    @property
    def est(self) -> tuple[float, float, float]:
        return float(self.st[ST_CF]), float(self.st[ST_RHO]), float(self.st[ST_BIAS])

    @property
    def kin(self) -> float:
        return float(self.st[ST_KINF])

    def compute(self, k: int, t: float, state: Any,
                prev: Mapping[str, Any]) -> dict[str, tuple[float, ...]]:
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

    def diagnostics(self) -> tuple[int, str, dict[str, str]]:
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
