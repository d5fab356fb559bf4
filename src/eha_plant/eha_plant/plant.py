"""EHA plant: fixed-step RK4 of eq. (1)-(6), the input held over each control period.

The integration kernel is a plain Python function jitted with numba (``@njit(cache=True)``)
when numba is importable and EHA_NO_JIT is not set to 1; it is bit-for-bit the same
arithmetic either way (up to the compiler's floating-point contraction).
"""

import math
from collections.abc import Sequence
from typing import NamedTuple, cast

from eha_plant import dynamics
from eha_plant.disturbance import NO_DISTURBANCE, LumpedDisturbance, lumped
from eha_plant.fault import LeakageFault, leakage_cf
from eha_plant.jit import JIT as JIT  # re-exported
from eha_plant.jit import jitable
from eha_plant.jit import njit as njit  # re-exported
from eha_plant.parameters import KernelParams as KernelParams  # re-exported
from eha_plant.parameters import PlantParameters


class Truth(NamedTuple):
    """The scoring truth: sigma1 [N], sigma2 [N/s], cf [m^3/(s Pa^0.5)], p_l [Pa]."""

    sigma1: float
    sigma2: float
    cf: float
    p_l: float


#: the bench forces' configuration (eha_plant.realism.mechanics_config, :func:`bench_force`)
Mechanics = tuple[float, float, float, float, float, float, float, float, float, float, float]
#: (z, v, F): position [m], velocity [m/s], force A P_L [N]
State = tuple[float, float, float]

#: the bench forces' configuration of a plant without them (see :func:`bench_force`)
NO_MECHANICS: Mechanics = (0.0, 0.0, 1.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)



def _deriv(t: float, v: float, F: float, u: float, p: KernelParams, fa: float, fv: float,
           la: float, qa: float, w: float, cf0: float, alpha: float, t0: float,
           fon: float) -> tuple[float, float]:
    """(v' [m/s^2], F' [N/s]) of eq. (1)-(6) in flow form, from the terms of
    eha_plant.dynamics: eq. (1) m v' = f2 + F + sigma1, eq. (3) :func:`dynamics.force_rate`
    with the valve flow of eq. (2) and the fault leakage of eq. (5)-(6); the disturbances
    ``fa .. w`` (LumpedDisturbance.kernel_args) and the fault ``cf0 .. fon``
    (LeakageFault.kernel_args)."""
    p_l = F / p.A
    q_l = dynamics.valve_flow(u, p_l, p)
    ups = dynamics.leakage_flow(leakage_cf(t, cf0, alpha, t0, fon), p_l)
    s1, q_le = lumped(t, v, fa, fv, la, qa, w)
    dv = (dynamics.f2(v, p) + F + s1) / p.m
    dF = dynamics.force_rate(q_l, v, p_l, ups, q_le, p)
    return dv, dF


_deriv = njit(cache=True)(_deriv)


def _rk4_end(z: float, v: float, F: float, h: float, v2: float, v3: float, v4: float,
             a1: float, a2: float, a3: float, a4: float, b1: float, b2: float, b3: float,
             b4: float) -> State:
    """(z [m], v [m/s], F [N]) one RK4 step of h [s] on, from the four stages' slopes (of z:
    v, v2, v3, v4; of v: a1..a4 [m/s^2]; of F: b1..b4 [N/s]), the classical weights."""
    return (z + h / 6.0 * (v + 2.0 * v2 + 2.0 * v3 + v4),
            v + h / 6.0 * (a1 + 2.0 * a2 + 2.0 * a3 + a4),
            F + h / 6.0 * (b1 + 2.0 * b2 + 2.0 * b3 + b4))


_rk4_end = njit(cache=True)(_rk4_end)


def _rk4(z: float, v: float, F: float, u: float, t: float, h: float, n: int, beta_e: float,
         ks: float, kb: float, m: float, A: float, Ps: float, Vc: float, C0: float,
         fa: float, fv: float, la: float, qa: float, w: float, cf0: float, alpha: float,
         t0: float, fon: float) -> State:
    p = KernelParams(beta_e, ks, kb, m, A, Ps, Vc, C0)
    for i in range(n):
        ti = t + i * h
        a1, b1 = _deriv(ti, v, F, u, p, fa, fv, la, qa, w, cf0, alpha, t0, fon)
        v2 = v + 0.5 * h * a1
        F2 = F + 0.5 * h * b1
        a2, b2 = _deriv(ti + 0.5 * h, v2, F2, u, p, fa, fv, la, qa, w, cf0, alpha, t0, fon)
        v3 = v + 0.5 * h * a2
        F3 = F + 0.5 * h * b2
        a3, b3 = _deriv(ti + 0.5 * h, v3, F3, u, p, fa, fv, la, qa, w, cf0, alpha, t0, fon)
        v4 = v + h * a3
        F4 = F + h * b3
        a4, b4 = _deriv(ti + h, v4, F4, u, p, fa, fv, la, qa, w, cf0, alpha, t0, fon)
        z, v, F = _rk4_end(z, v, F, h, v2, v3, v4, a1, a2, a3, a4, b1, b2, b3, b4)
    return z, v, F


_rk4 = njit(cache=True)(_rk4)


@jitable
def bench_force(z: float, v: float, ext: Sequence[float]) -> float:
    """Force [N] on the piston of the bench elements inside the integrator (eha_plant.realism
    ``mechanics_config``: ``ext`` = (Fc, Fs, vs, bv, v_eps, F0, kl, z_min, z_max, k_stop,
    c_stop)), added to eq. (1)'s right-hand side:

    - seal friction, Coulomb + Stribeck + viscous, tanh-regularised at v_eps (smooth for
      RK4): -(Fc + Fs exp(-(v/vs)^2)) tanh(v/v_eps) - bv v;
    - external load (a preloaded spring, e.g. a load cylinder or gravity plus a spring):
      -(F0 + kl z);
    - end stops (when z_max > z_min): a stiff spring-damper k_stop, c_stop that only pushes,
      -max(k_stop (z - z_max) + c_stop v, 0) beyond z_max, max(k_stop (z_min - z) - c_stop v,
      0) below z_min."""
    fc, fs, vs, bv, veps, f0, kl, zmin, zmax, kstop, cstop = ext
    f = -(fc + fs * math.exp(-(v / vs) * (v / vs))) * math.tanh(v / veps) - bv * v
    f = f - (f0 + kl * z)
    if zmax > zmin:
        if z > zmax:
            f = f - max(kstop * (z - zmax) + cstop * v, 0.0)
        elif z < zmin:
            f = f + max(kstop * (zmin - z) - cstop * v, 0.0)
    return f


@jitable
def end_stop_contact(z: float, ext: Sequence[float]) -> float:
    """+1 at the extended end stop (z > z_max), -1 at the retracted one (z < z_min), else 0
    (and 0 without end stops)."""
    zmin, zmax = ext[7], ext[8]
    if zmax > zmin:
        if z > zmax:
            return 1.0
        if z < zmin:
            return -1.0
    return 0.0


def _rk4x(z: float, v: float, F: float, u: float, t: float, h: float, n: int, beta_e: float,
          ks: float, kb: float, m: float, A: float, Ps: float, Vc: float, C0: float,
          fa: float, fv: float, la: float, qa: float, w: float, cf0: float, alpha: float,
          t0: float, fon: float, ext: Mechanics) -> State:
    """:func:`_rk4` with the bench's forces on the piston (:func:`bench_force`, which needs z
    at every RK4 stage). A separate kernel, so that a plant without them runs :func:`_rk4`
    unchanged, bit for bit and as fast."""
    p = KernelParams(beta_e, ks, kb, m, A, Ps, Vc, C0)
    for i in range(n):
        ti = t + i * h
        a1, b1 = _deriv(ti, v, F, u, p, fa, fv, la, qa, w, cf0, alpha, t0, fon)
        a1 = a1 + bench_force(z, v, ext) / m
        z2 = z + 0.5 * h * v
        v2 = v + 0.5 * h * a1
        F2 = F + 0.5 * h * b1
        a2, b2 = _deriv(ti + 0.5 * h, v2, F2, u, p, fa, fv, la, qa, w, cf0, alpha, t0, fon)
        a2 = a2 + bench_force(z2, v2, ext) / m
        z3 = z + 0.5 * h * v2
        v3 = v + 0.5 * h * a2
        F3 = F + 0.5 * h * b2
        a3, b3 = _deriv(ti + 0.5 * h, v3, F3, u, p, fa, fv, la, qa, w, cf0, alpha, t0, fon)
        a3 = a3 + bench_force(z3, v3, ext) / m
        z4 = z + h * v3
        v4 = v + h * a3
        F4 = F + h * b3
        a4, b4 = _deriv(ti + h, v4, F4, u, p, fa, fv, la, qa, w, cf0, alpha, t0, fon)
        a4 = a4 + bench_force(z4, v4, ext) / m
        z, v, F = _rk4_end(z, v, F, h, v2, v3, v4, a1, a2, a3, a4, b1, b2, b3, b4)
    return z, v, F


_rk4x = njit(cache=True)(_rk4x)


@jitable
def next_time(t: float, Ts: float) -> float:
    """t + Ts, snapped to the whole nanosecond when within 1e-3 ns of it (no drift of k Ts)."""
    t = t + Ts
    ns = round(t * 1e9)
    return ns / 1e9 if abs(t * 1e9 - ns) < 1e-3 else t


class EHAPlant:
    """The EHA of eq. (1)-(6) integrated with fixed-step RK4 (``substeps`` per step)."""

    def __init__(self, params: PlantParameters | None = None,
                 disturbance: LumpedDisturbance | None = None, fault: LeakageFault | None = None,
                 x0: Sequence[float] = (0.0, 0.0, 0.0), t0: float = 0.0, substeps: int = 50,
                 mechanics: Sequence[float] | None = None) -> None:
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
        x = tuple(float(x) for x in x0)
        if len(x) != 3 or not all(math.isfinite(xi) for xi in x):
            raise ValueError(f'x0 must be three finite numbers, got {x!r}')
        if not math.isfinite(float(t0)):
            raise ValueError('t0 must be finite')
        self._x: State = (x[0], x[1], x[2])
        self.t = float(t0)
        p = self.params
        self._pargs = (p.beta_e, p.ks, p.kb, p.m, p.A, p.Ps, p.Vc, p.C0)
        #: the bench's forces on the piston (bench_force), None: none (the kernel _rk4)
        self.mechanics: Mechanics | None = (
            cast(Mechanics, tuple(float(x) for x in mechanics)) if mechanics is not None
            else None)

    @property
    def state(self) -> State:
        return self._x

    def step(self, u: float, Ts: float) -> State:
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
        if self.mechanics is None:
            z, v, F = _rk4(z, v, F, u, self.t, h, self.substeps, *self._pargs,
                           *self.disturbance.kernel_args(), *fargs)
        else:
            z, v, F = _rk4x(z, v, F, u, self.t, h, self.substeps, *self._pargs,
                            *self.disturbance.kernel_args(), *fargs, self.mechanics)
        if not (math.isfinite(z) and math.isfinite(v) and math.isfinite(F)):
            raise FloatingPointError(f'plant state diverged at t = {self.t + Ts:.6f} s')
        self._x = (z, v, F)
        self.t = next_time(self.t, Ts)
        return self._x

    def truth(self) -> Truth:
        """Truth(sigma1 [N], sigma2 [N/s], cf, p_l [Pa]) at the current t and state."""
        p = self.params
        z, v, F = self._x
        cf = self.fault.cf(self.t) if self.fault is not None else 0.0
        s1 = self.disturbance.sigma1(self.t, v)
        s2 = dynamics.sigma2(self.disturbance.q_le(self.t), cf, F, p)
        return Truth(s1, s2, cf, F / p.A)
