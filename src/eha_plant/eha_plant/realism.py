"""Realistic sensing and actuation as plant stages (eha_plant.stages), from the plant's
``realism.*`` rows (eha_plant.model_params). Every row's default is "off", so the canonical
``ideal`` profile builds no stage and draws nothing. The ``realistic`` profile's values and
their sources are in eha_bringup.system (``REALISTIC``) and docs/paper-mapping.md section 7.

Actuator (u [V] -> u applied over the step, after the +-u_max clamp):
- valve gain tolerance: ``u * realism.valve_gain`` (the real flow gain differs from ks);
- servo-valve spool dynamics, first or second order (``realism.valve_order``), bandwidth
  ``realism.valve_bandwidth`` [Hz], damping ``realism.valve_damping``. Discretised exactly
  over the control period (matrix exponential, command held): the stage returns the exact
  mean of the spool position over [t_k, t_k+1] (the plant holds one u per step) and carries
  the spool state exactly to t_k+1.

Sensor ((z, v, F) true -> measured):
- position encoder: Gaussian noise ``realism.z_noise`` then quantisation to
  ``realism.z_quantum`` (round to nearest);
- velocity: with ``realism.v_from_z`` the backward difference of the measured position,
  low-passed by an exact first-order filter at ``realism.v_cutoff`` Hz (0: none); otherwise
  the true v;
- force F = A P_L from pressure sensors (``realism.p_sensors``): 2 = two chamber sensors
  P1 = (Ps + P_L)/2, P2 = (Ps - P_L)/2 (symmetric critically-centred valve), each with noise
  ``realism.p_noise`` and quantisation ``realism.p_quantum``, P_L = P1 - P2; 1 = one
  differential P_L sensor with that noise and quantisation; 0 = the true F.

Draw order per sample (one generator): z noise, then the pressure noises (P1, P2 or P_L).
"""

import math

import numpy as np


def expm(a):
    """Matrix exponential (scaling and squaring of a Taylor series: small matrices only)."""
    a = np.asarray(a, dtype=float)
    norm = np.abs(a).sum(axis=1).max()
    s = max(0, int(math.ceil(math.log2(norm))) + 1) if norm > 0 else 0
    b = a / 2.0 ** s
    out = np.eye(len(a))
    term = np.eye(len(a))
    for i in range(1, 20):
        term = term @ b / i
        out = out + term
    for _ in range(s):
        out = out @ out
    return out


def valve_matrices(order, bandwidth, damping, ts):
    """(Ad, Bd, Cm, Dm) of the spool model x' = A x + B u, y = C x, exactly discretised with
    u held over ts: x_k+1 = Ad x_k + Bd u_k, mean of y over the step = Cm x_k + Dm u_k."""
    w = 2.0 * math.pi * bandwidth
    if order == 1:
        a = np.array([[-w]])
        b = np.array([[w]])
        c = np.array([[1.0]])
    elif order == 2:
        a = np.array([[0.0, 1.0], [-w * w, -2.0 * damping * w]])
        b = np.array([[0.0], [w * w]])
        c = np.array([[1.0, 0.0]])
    else:
        raise ValueError(f'realism.valve_order must be 0, 1 or 2, got {order!r}')
    n = len(a)
    # augmented exponential: [[A, B, 0], [0, 0, 0], ...] gives the state; integrating the
    # state over the step gives the mean: d/dt [x; u; I] = [[A, B, 0]; [0, 0, 0]; [C, 0, 0]]
    big = np.zeros((n + 2, n + 2))
    big[:n, :n] = a
    big[:n, n:n + 1] = b
    big[n + 1:, :n] = c
    e = expm(big * ts)
    ad, bd = e[:n, :n], e[:n, n]
    cm, dm = e[n + 1, :n] / ts, e[n + 1, n] / ts
    return ad, bd, cm, dm


class ValveGain:
    def __init__(self, gain):
        self.gain = float(gain)

    def __call__(self, t, u):
        return u * self.gain


class ServoValve:
    """Spool dynamics, exact over the step; the spool starts at rest at 0."""

    def __init__(self, order, bandwidth, damping, ts):
        self.ad, self.bd, self.cm, self.dm = valve_matrices(order, bandwidth, damping, ts)
        self.x = np.zeros(len(self.ad))

    def __call__(self, t, u):
        mean = float(self.cm @ self.x + self.dm * u)
        self.x = self.ad @ self.x + self.bd * u
        return mean

    def state(self):
        return float(self.x[0])


def _quantise(x, q):
    return q * math.floor(x / q + 0.5) if q > 0.0 else x


class Sensors:
    """Encoder, velocity from it and pressure sensors (see the module docstring)."""

    def __init__(self, values, ts, rng):
        self.rng = rng
        self.ts = float(ts)
        self.zq = values['realism.z_quantum']
        self.zn = values['realism.z_noise']
        self.v_from_z = values['realism.v_from_z']
        fc = values['realism.v_cutoff']
        self.va = math.exp(-2.0 * math.pi * fc * self.ts) if fc > 0.0 else 0.0
        self.p_sensors = values['realism.p_sensors']
        self.pn = values['realism.p_noise']
        self.pq = values['realism.p_quantum']
        self.A = values['plant.A']
        self.Ps = values['plant.Ps']
        self.z_prev = None
        self.v_f = 0.0

    def _pressure(self, p):
        if self.pn > 0.0:
            p = p + self.pn * self.rng.standard_normal()
        return _quantise(p, self.pq)

    def __call__(self, t, x):
        z, v, f = x
        zm = z + self.zn * self.rng.standard_normal() if self.zn > 0.0 else z
        zm = _quantise(zm, self.zq)
        if self.v_from_z:
            raw = 0.0 if self.z_prev is None else (zm - self.z_prev) / self.ts
            self.z_prev = zm
            self.v_f = self.va * self.v_f + (1.0 - self.va) * raw
            v = self.v_f
        if self.p_sensors == 2:
            p_l = f / self.A
            p1 = self._pressure(0.5 * (self.Ps + p_l))
            p2 = self._pressure(0.5 * (self.Ps - p_l))
            f = self.A * (p1 - p2)
        elif self.p_sensors == 1:
            f = self.A * self._pressure(f / self.A)
        return (zm, v, f)


def sensing_active(values):
    return (values['realism.z_quantum'] > 0.0 or values['realism.z_noise'] > 0.0
            or values['realism.v_from_z'] or values['realism.p_sensors'] != 0)


def actuator_stages(values, ts, rng):
    out = []
    if values.get('realism.valve_gain', 1.0) != 1.0:
        out.append(ValveGain(values['realism.valve_gain']))
    order = values.get('realism.valve_order', 0)
    if order:
        out.append(ServoValve(order, values['realism.valve_bandwidth'],
                              values['realism.valve_damping'], ts))
    return out


def sensor_stages(values, ts, rng):
    if 'realism.z_quantum' not in values or not sensing_active(values):
        return []
    return [Sensors(values, ts, rng)]
