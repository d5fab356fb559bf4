"""Mismatched disturbance observer, eq. (13) with the mass m inserted (paper-notes section 2).

    sigma1_hat = chi1 + kappa1 m v
    chi1'      = -kappa1 chi1 - kappa1 (f2 + F + kappa1 m v) + s

Discretised as every observer here (:mod:`eha_observers.zoh_observer`): w uses the step-(k-1)
measurements (v, F) and the position loop's s_{k-1}.
"""

from eha_plant.dynamics import f2
from eha_plant.jit import jitable

from eha_observers.zoh_observer import ZOHObserver


class MismatchedObserver(ZOHObserver):
    """``update(v_k, F_k, s_prev)`` -> sigma1_hat_k [N]; kappa1 [1/s] is the bandwidth."""

    name = 'mismatched observer'

    def measured(self, v, F):
        return self.params.m * v

    def drive(self, prev, now, s_prev):
        vp, Fp = prev
        return mismatched_drive(self.kappa, self.params, vp, Fp, s_prev)


@jitable
def mismatched_drive(k, p, vp, Fp, s_prev):
    """w_{k-1} of eq. (13) [N/s] (kappa1 = k, s_prev = s_{k-1} [N])."""
    return -k * (f2(vp, p) + Fp + k * p.m * vp) + s_prev
