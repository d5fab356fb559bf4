"""EHA plant: fixed-step RK4 of eq. (1)-(6), the input held over each control period.

The integration kernel is a plain Python function jitted with numba (``@njit(cache=True)``)
when numba is importable and EHA_NO_JIT is not set to 1; it is bit-for-bit the same
arithmetic either way (up to the compiler's floating-point contraction).
"""

import math
from collections import namedtuple

from eha_plant import dynamics
from eha_plant.disturbance import NO_DISTURBANCE, LumpedDisturbance
from eha_plant.jit import JIT, jitable, njit  # noqa: F401 - JIT, njit: re-exported
from eha_plant.parameters import PlantParameters

Truth = namedtuple('Truth', 'sigma1 sigma2 cf p_l')


def _deriv(t, v, F, u, beta_e, ks, kb, m, A, Ps, Vc, C0,
           fa, fv, la, qa, w, cf0, alpha, t0, fon):
    p_l = F / A
    if u > 0.0:
        arg = Ps - p_l
    elif u < 0.0:
        arg = Ps + p_l
    else:
        arg = Ps
    if arg < 0.0:
        arg = 0.0
    q_l = ks * u * math.sqrt(arg)
    cf = 0.0
    if fon > 0.0 and t >= t0:
        cf = (1.0 - math.exp(-alpha * (t - t0))) * cf0
    if p_l > 0.0:
        ups = cf * math.sqrt(p_l)
    elif p_l < 0.0:
        ups = -cf * math.sqrt(-p_l)
    else:
        ups = 0.0
    sw = math.sin(w * t)
    s1 = -fa * math.tanh(v / fv) + la * sw
    q_le = qa * sw
    dv = (-kb * v + F + s1) / m
    dF = (4.0 * A * beta_e / Vc) * (q_l - A * v - C0 * p_l - ups + q_le)
    return dv, dF


_deriv = njit(cache=True)(_deriv)


def _rk4(z, v, F, u, t, h, n, beta_e, ks, kb, m, A, Ps, Vc, C0,
         fa, fv, la, qa, w, cf0, alpha, t0, fon):
    for i in range(n):
        ti = t + i * h
        a1, b1 = _deriv(ti, v, F, u, beta_e, ks, kb, m, A, Ps, Vc, C0,
                        fa, fv, la, qa, w, cf0, alpha, t0, fon)
        v2 = v + 0.5 * h * a1
        F2 = F + 0.5 * h * b1
        a2, b2 = _deriv(ti + 0.5 * h, v2, F2, u, beta_e, ks, kb, m, A, Ps, Vc, C0,
                        fa, fv, la, qa, w, cf0, alpha, t0, fon)
        v3 = v + 0.5 * h * a2
        F3 = F + 0.5 * h * b2
        a3, b3 = _deriv(ti + 0.5 * h, v3, F3, u, beta_e, ks, kb, m, A, Ps, Vc, C0,
                        fa, fv, la, qa, w, cf0, alpha, t0, fon)
        v4 = v + h * a3
        F4 = F + h * b3
        a4, b4 = _deriv(ti + h, v4, F4, u, beta_e, ks, kb, m, A, Ps, Vc, C0,
                        fa, fv, la, qa, w, cf0, alpha, t0, fon)
        z = z + h / 6.0 * (v + 2.0 * v2 + 2.0 * v3 + v4)
        v = v + h / 6.0 * (a1 + 2.0 * a2 + 2.0 * a3 + a4)
        F = F + h / 6.0 * (b1 + 2.0 * b2 + 2.0 * b3 + b4)
    return z, v, F


_rk4 = njit(cache=True)(_rk4)


@jitable
def next_time(t, Ts):
    """t + Ts, snapped to the whole nanosecond when within 1e-3 ns of it (no drift of k Ts)."""
    t = t + Ts
    ns = round(t * 1e9)
    return ns / 1e9 if abs(t * 1e9 - ns) < 1e-3 else t


class EHAPlant:
    """The EHA of eq. (1)-(6) integrated with fixed-step RK4 (``substeps`` per step)."""

    def __init__(self, params=None, disturbance=None, fault=None, x0=(0.0, 0.0, 0.0),
                 t0=0.0, substeps=50):
        self.params = (params or PlantParameters()).validate()
        self.disturbance = disturbance if disturbance is not None else NO_DISTURBANCE
        if not isinstance(self.disturbance, LumpedDisturbance):
            raise TypeError('disturbance must be a LumpedDisturbance')
        self.disturbance.validate()
        self.fault = fault
        substeps = int(substeps)
        if substeps < 1:
            raise ValueError(f'substeps must be >= 1, got {substeps}')
        self.substeps = substeps
        x0 = tuple(float(x) for x in x0)
        if len(x0) != 3 or not all(math.isfinite(x) for x in x0):
            raise ValueError(f'x0 must be three finite numbers, got {x0!r}')
        if not math.isfinite(float(t0)):
            raise ValueError('t0 must be finite')
        self._x = x0
        self.t = float(t0)
        p = self.params
        self._pargs = (p.beta_e, p.ks, p.kb, p.m, p.A, p.Ps, p.Vc, p.C0)

    @property
    def state(self):
        return self._x

    def step(self, u, Ts):
        """Hold u [V] over [t, t + Ts] and integrate; raises ValueError for non-finite u or Ts."""
        u = float(u)
        Ts = float(Ts)
        if not math.isfinite(u):
            raise ValueError(f'plant input u must be finite, got {u!r}')
        if not math.isfinite(Ts) or Ts <= 0.0:
            raise ValueError(f'control period must be finite and > 0, got {Ts!r}')
        h = Ts / self.substeps
        fargs = self.fault.kernel_args() if self.fault is not None else (0.0, 1.0, 0.0, 0.0)
        z, v, F = self._x
        z, v, F = _rk4(z, v, F, u, self.t, h, self.substeps, *self._pargs,
                       *self.disturbance.kernel_args(), *fargs)
        if not (math.isfinite(z) and math.isfinite(v) and math.isfinite(F)):
            raise FloatingPointError(f'plant state diverged at t = {self.t + Ts:.6f} s')
        self._x = (z, v, F)
        self.t = next_time(self.t, Ts)
        return self._x

    def truth(self):
        """Truth(sigma1 [N], sigma2 [N/s], cf, p_l [Pa]) at the current t and state."""
        p = self.params
        z, v, F = self._x
        cf = self.fault.cf(self.t) if self.fault is not None else 0.0
        s1 = self.disturbance.sigma1(self.t, v)
        s2 = dynamics.sigma2(self.disturbance.q_le(self.t), cf, F, p)
        return Truth(s1, s2, cf, F / p.A)
