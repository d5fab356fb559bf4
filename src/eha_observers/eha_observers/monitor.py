"""The fault monitor block (eha_common.blocks; docs/faults.md): detection, isolation and
estimation from the observers' estimates and the measured state. It only reads: adding it
changes no other block's numbers.

Step k reads the state y_k and, of step k-1, sigma1_hat, sigma2_hat and u. Three residuals:

- **flow** (the matched DO): sigma2 = (4 A beta_e / Vc) (q_Le - Cf sqrt|P_L| sign P_L)
  (eq. 5-7, ``eha_plant.dynamics.sigma2``), and a valve fault adds the flow the nominal
  eq. 2 does not see. With q = sigma2_hat Vc / (4 A beta_e) an exponentially weighted least
  squares fit (window ``monitor.window``)
  ``q = -Cf phi + (rho - 1) Q_nom(u) + b psi(u)``, phi = sqrt|P_L| sign P_L,
  Q_nom = ks u sqrt(Ps - sign(u) P_L), psi = ks sqrt(Ps - sign(u) P_L), gives cf_hat,
  rho_hat and bias_hat (leakage, valve loss of effectiveness, valve bias);
- **kinematic**: r = (z_k - z_k-1) / Ts - (v_k + v_k-1) / 2 is ~0 for a healthy position
  sensor (z' = v); a bias step, a drift or a stuck sensor breaks it (position sensor);
- **force balance** (the mismatched DO): |sigma1_hat| beyond what friction and load give
  (a biased pressure sensor shifts F = A P_L, which the DO absorbs into sigma1_hat).

Alarm: a residual beyond its threshold for ``monitor.persist`` consecutive steps (the
kinematic one: ``monitor.kin_persist`` steps, or one step beyond ``monitor.kin_spike``: a
bias step shows in one sample only), after
``monitor.t_start``; latched until the monitor's ``monitor.reset`` parameter is toggled. The
isolated type is the first check to trip (in CHECKS order within a step); ``alarm_code``
keeps the bit of every check that tripped.
Thresholds: docs/faults.md (set from disturbance-only case1 runs).
"""

import math

import numpy as np
from eha_common.params import COMMON_PARAMS, ParamSpec
from eha_common.registry import FAULT_TYPES
from eha_plant.dynamics import sign
from eha_plant.model_params import PLANT_MODEL_PARAMS, plant_parameters
from eha_plant.plant import njit

from eha_common import topics as T

#: the monitor's rows (defaults: the thresholds of docs/faults.md)
MONITOR_ROWS = (
    ParamSpec('monitor.window', 1.0, 'Time constant [s] of the weighted least-squares fit.',
              min=1e-3, max=1e3),
    ParamSpec('monitor.t_start', 1.0, 'No alarm before this sim time [s] (start transient).',
              min=0.0, max=1e6),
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
    ParamSpec('monitor.kin_persist', 10, 'Steps |dz/dt - v| must stay above '
              'monitor.kin_threshold (an abrupt valve fault gives two steps above it).',
              min=1, max=100000),
    ParamSpec('monitor.sigma1_threshold', 30.0, 'Pressure sensor alarm: |sigma1_hat| above '
              'this [N].', min=0.0, max=1e9),
    ParamSpec('monitor.reset', False, 'Toggle to clear a latched alarm.'),
)
MONITOR_PARAMS = COMMON_PARAMS + PLANT_MODEL_PARAMS + MONITOR_ROWS

_S1 = T.LAYOUTS[T.SIGMA1].index('sigma1_hat')
_S2 = T.LAYOUTS[T.SIGMA2].index('sigma2_hat')
_U = T.LAYOUTS[T.COMMAND].index('u')
#: the residual checks in order: (fault type, estimate key)
CHECKS = ('leakage', 'valve_loe', 'valve_bias', 'position_sensor', 'pressure_sensor')


def _det3(a00, a01, a02, a10, a11, a12, a20, a21, a22):
    return (a00 * (a11 * a22 - a12 * a21) - a01 * (a10 * a22 - a12 * a20)
            + a02 * (a10 * a21 - a11 * a20))


def _wls_step(R, r, f0, f1, f2, q, lam):
    """Exponentially weighted least squares of q = theta . f, one sample: updates R (upper
    triangle) and r in place, returns (cf_hat, rho_hat, bias_hat). Scaled (the regressors
    differ by orders of magnitude), lightly regularised, solved by Cramer's rule."""
    f = (f0, f1, f2)
    for i in range(3):
        r[i] = lam * r[i] + q * f[i]
        for j in range(i, 3):
            R[i, j] = lam * R[i, j] + f[i] * f[j]
    d0 = math.sqrt(R[0, 0]) or 1.0
    d1 = math.sqrt(R[1, 1]) or 1.0
    d2 = math.sqrt(R[2, 2]) or 1.0
    a00 = R[0, 0] / (d0 * d0) + 1e-6
    a01 = R[0, 1] / (d0 * d1)
    a02 = R[0, 2] / (d0 * d2)
    a11 = R[1, 1] / (d1 * d1) + 1e-6
    a12 = R[1, 2] / (d1 * d2)
    a22 = R[2, 2] / (d2 * d2) + 1e-6
    b0, b1, b2 = r[0] / d0, r[1] / d1, r[2] / d2
    det = _det3(a00, a01, a02, a01, a11, a12, a02, a12, a22)
    t0 = _det3(b0, a01, a02, b1, a11, a12, b2, a12, a22) / det / d0
    t1 = _det3(a00, b0, a02, a01, b1, a12, a02, b2, a22) / det / d1
    t2 = _det3(a00, a01, b0, a01, a11, b1, a02, a12, b2) / det / d2
    return t0, 1.0 + t1, t2


_det3 = njit(cache=True)(_det3)
_wls_step = njit(cache=True)(_wls_step)


class FaultMonitorCore:
    def __init__(self, values, ts):
        self.ts = float(ts)
        self.apply(values)
        self.R = np.zeros((3, 3))                # upper triangle used
        self.r = np.zeros(3)
        self.prev_state = None
        self.prev_u = 0.0           # u_k-2: the input behind sigma2_hat_k-1
        self.code = 0
        self.first = None           # the isolated type
        self.t_alarm = None
        self.counts = dict.fromkeys(CHECKS, 0)
        self.est = (0.0, 1.0, 0.0)
        self.kin = 0.0

    def apply(self, values):
        self.params = plant_parameters(values)
        self.v = dict(values)
        p = self.params
        self.K = 4.0 * p.A * p.beta_e / p.Vc
        self.lam = math.exp(-self.ts / values['monitor.window'])
        if getattr(self, '_reset', values['monitor.reset']) != values['monitor.reset']:
            self.code, self.first, self.t_alarm = 0, None, None
            self.counts = dict.fromkeys(CHECKS, 0)
        self._reset = values['monitor.reset']

    def _fit(self, state_prev, u_prev, sigma2_hat):
        """One step of the weighted least squares (a 3 x 3 at 1 kHz: the jitted kernel)."""
        p = self.params
        p_l = state_prev[2] / p.A
        root = math.sqrt(max(p.Ps - sign(u_prev) * p_l, 0.0))
        return _wls_step(self.R, self.r, -math.sqrt(abs(p_l)) * sign(p_l),
                         p.ks * u_prev * root, p.ks * root, sigma2_hat / self.K, self.lam)

    def compute(self, k, t, state, prev):
        v = self.v
        sigma1_hat = prev['sigma1'][_S1]
        sigma2_hat = prev['sigma2'][_S2]
        u_prev = prev['command'][_U]
        if self.prev_state is not None:
            self.est = self._fit(self.prev_state, self.prev_u, sigma2_hat)
            zp, vp, _ = self.prev_state
            self.kin = (state[0] - zp) / self.ts - 0.5 * (state[1] + vp)
        cf_hat, rho_hat, bias_hat = self.est
        self.prev_state = tuple(state)
        self.prev_u = u_prev
        if t >= v['monitor.t_start']:
            beyond = {'leakage': cf_hat > v['monitor.cf_threshold'],
                      'valve_loe': 1.0 - rho_hat > v['monitor.rho_threshold'],
                      'valve_bias': abs(bias_hat) > v['monitor.bias_threshold'],
                      'position_sensor': abs(self.kin) > v['monitor.kin_threshold'],
                      'pressure_sensor': abs(sigma1_hat) > v['monitor.sigma1_threshold']}
            for name in CHECKS:
                self.counts[name] = self.counts[name] + 1 if beyond[name] else 0
                need = v['monitor.kin_persist' if name == 'position_sensor'
                         else 'monitor.persist']
                if name == 'position_sensor' and abs(self.kin) > v['monitor.kin_spike']:
                    need = 1
                if self.counts[name] >= need and \
                        not self.code & FAULT_TYPES[name].code:
                    self.code |= FAULT_TYPES[name].code
                    if self.first is None:
                        self.first, self.t_alarm = name, t
        return {T.ALARM: (1.0 if self.code else 0.0, float(self.code), cf_hat, rho_hat,
                          bias_hat, self.kin)}

    def diagnostics(self):
        """(level 0/1/2, message, {key: value}) for /diagnostics (eha_common.sampled_node)."""
        cf_hat, rho_hat, bias_hat = self.est
        values = {'alarm': str(bool(self.code)), 'alarm_code': str(self.code),
                  'detected': ','.join(n for n in CHECKS if self.code & FAULT_TYPES[n].code),
                  'isolated': self.first or '', 't_alarm': '' if self.t_alarm is None
                  else f'{self.t_alarm:.3f}', 'cf_hat': f'{cf_hat:.6g}',
                  'rho_hat': f'{rho_hat:.6g}', 'bias_hat': f'{bias_hat:.6g}',
                  'kin_residual': f'{self.kin:.6g}'}
        if not self.code:
            return 0, 'no fault', values
        return 2, f'fault: {self.first} (t = {self.t_alarm:.3f} s)', values
