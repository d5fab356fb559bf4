"""Mismatched disturbance observer, eq. (13) with the mass m inserted (paper-notes section 2).

    sigma1_hat = chi1 + kappa1 m v
    chi1'      = -kappa1 chi1 - kappa1 (f2 + F + kappa1 m v) + s

Discretised as every observer here (:mod:`eha_observers.zoh_observer`): w uses the step-(k-1)
measurements (v, F) and the position loop's s_{k-1}.
"""

from eha_plant.dynamics import f2
from eha_plant.jit import jitable
from eha_plant.parameters import PlantParameters

from eha_observers.zoh_observer import ZOHObserver, zoh_update


@jitable
def mismatched_drive(k: float, p: PlantParameters, vp: float, Fp: float,
                     s_prev: float) -> float:
    """w_{k-1} of eq. (13) [N/s] (kappa1 = k, s_prev = s_{k-1} [N])."""
    return -k * (f2(vp, p) + Fp + k * p.m * vp) + s_prev


@jitable
def mismatched_step(k: float, p: PlantParameters, a: float, b: float, first: bool,
                    chi: float, vp: float, Fp: float, v: float, F: float,
                    s_prev: float) -> tuple[float, bool, float, float, float]:
    """(sigma1_hat_k [N], first, chi_k, v_k, F_k): one update of eq. (13), x = m v."""
    est, chi = zoh_update(a, b, k, first, chi, p.m * v,
                          mismatched_drive(k, p, vp, Fp, s_prev))
    return est, False, chi, v, F


class MismatchedObserver(ZOHObserver):
    """``update(v_k, F_k, s_prev)`` -> sigma1_hat_k [N]; kappa1 [1/s] is the bandwidth."""

    name = 'mismatched observer'
    STEP = staticmethod(mismatched_step)
    INPUT = 's'                    # s_{k-1} of /eha/position_loop/desired_force
