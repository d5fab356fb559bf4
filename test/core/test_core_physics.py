"""One physics: the plant's integration kernel (eq. 1-6 in flow form, plant._deriv) against
the eq. (7) form the controllers, observers and the truth use (eha_plant.dynamics):

    m v' = f2 + F + sigma1,    F' = f3 + g3 u + sigma2

on random states, inputs, times, disturbances, faults and parameter sets. The two forms group
the terms differently, so they agree to rounding: 1e-12 of the largest term."""

import math

import numpy as np
import pytest
from eha_plant.disturbance import LumpedDisturbance
from eha_plant.fault import LeakageFault
from eha_plant.parameters import PlantParameters
from eha_plant.plant import EHAPlant, KernelParams, _deriv

from eha_plant import dynamics

NOMINAL = PlantParameters()
REL = 1e-12


def _eq7(t, v, F, u, p, dist, fault):
    """(v', F', scale of v', scale of F') from eq. (7) with the dynamics module."""
    cf = fault.cf(t) if fault is not None else 0.0
    s1 = dist.sigma1(t, v)
    q_le = dist.q_le(t)
    f2, f3, g3 = dynamics.f2(v, p), dynamics.f3(v, F, p), dynamics.g3(F, u, p)
    s2 = dynamics.sigma2(q_le, cf, F, p)
    dv = (f2 + F + s1) / p.m
    dF = f3 + g3 * u + s2
    k = 4.0 * p.A * p.beta_e / p.Vc
    scale_v = (abs(f2) + abs(F) + abs(s1)) / p.m
    scale_F = (abs(f3) + abs(g3 * u) + k * abs(q_le)
               + k * abs(dynamics.leakage_flow(cf, F / p.A)))
    return dv, dF, scale_v, scale_F


def _random_case(rng):
    p = PlantParameters(**{name: getattr(NOMINAL, name) * rng.uniform(0.5, 2.0)
                           for name in ('beta_e', 'ks', 'kb', 'm', 'A', 'Ps', 'Vc', 'C0')})
    dist = LumpedDisturbance(friction_amp=rng.uniform(0, 20), friction_vel=rng.uniform(1e-4, 1e-2),
                             load_amp=rng.uniform(0, 50), leak_amp=rng.uniform(0, 1e-7),
                             omega=rng.uniform(0, 10), enabled=bool(rng.random() < 0.9))
    fault = None
    if rng.random() < 0.7:
        fault = LeakageFault(rng.choice([3.5e-11, 3.5e-8]) * rng.uniform(0.1, 2.0),
                             rng.uniform(0.5, 50.0), t0=rng.uniform(0, 20))
    t = rng.uniform(0, 30)
    v = rng.choice([0.0, rng.normal(0, 0.05), rng.normal(0, 1e-3)])
    F = rng.choice([0.0, rng.uniform(-1.3, 1.3) * p.A * p.Ps])  # includes |P_L| > Ps
    u = rng.choice([0.0, rng.uniform(-10, 10), rng.uniform(-1e-3, 1e-3)])
    return p, dist, fault, float(t), float(v), float(F), float(u)


def _kernel(fn, t, v, F, u, plant):
    """_deriv with the argument packing EHAPlant.step uses."""
    fargs = plant.fault.kernel_args() if plant.fault is not None else (0.0, 1.0, 0.0, 0.0)
    return fn(t, v, F, u, KernelParams(*plant._pargs), *plant.disturbance.kernel_args(), *fargs)


KERNELS = [pytest.param(_deriv, id='kernel')]
if hasattr(_deriv, 'py_func'):
    KERNELS.append(pytest.param(_deriv.py_func, id='kernel-python'))


@pytest.mark.parametrize('kernel', KERNELS)
def test_kernel_matches_eq7_form_on_random_cases(kernel):
    rng = np.random.default_rng(20240607)
    for _ in range(3000):
        p, dist, fault, t, v, F, u = _random_case(rng)
        plant = EHAPlant(p, dist, fault)
        dv, dF = _kernel(kernel, t, v, F, u, plant)
        ev, eF, sv, sF = _eq7(t, v, F, u, p, dist, fault)
        assert math.isfinite(dv) and math.isfinite(dF)
        assert abs(dv - ev) <= REL * sv, (p, dist, fault, t, v, F, u)
        assert abs(dF - eF) <= REL * sF, (p, dist, fault, t, v, F, u)


def test_kernel_matches_eq7_form_at_hand_points():
    # the sign branches of eq. (2) and (5), and the clamp of the sqrt argument at 0
    dist, fault = LumpedDisturbance(), LeakageFault(3.5e-8, 10.0, t0=1.0)
    plant = EHAPlant(NOMINAL, dist, fault)
    A, Ps = NOMINAL.A, NOMINAL.Ps
    for u in (-10.0, -0.3, 0.0, 0.3, 10.0):
        for F in (-1.5 * A * Ps, -A * Ps, -100.0, 0.0, 100.0, A * Ps, 1.5 * A * Ps):
            for v, t in ((0.0, 0.5), (0.02, 2.0), (-0.05, 7.3)):
                dv, dF = _kernel(_deriv, t, v, F, u, plant)
                ev, eF, sv, sF = _eq7(t, v, F, u, NOMINAL, dist, fault)
                assert abs(dv - ev) <= REL * sv
                assert abs(dF - eF) <= REL * sF
