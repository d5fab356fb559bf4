"""Matched disturbance observer, eq. (20) (paper-notes section 2).

    sigma2_hat = chi2 + kappa2 F
    chi2'      = -kappa2 chi2 - kappa2 (f3 + g3 u + kappa2 F)

Discretised as every observer here (:mod:`eha_observers.zoh_observer`), with u_{k-1} the
input the plant held over [t_{k-1}, t_k]:
    w = -kappa2 (f3(v_bar, F_bar) + g3(F_{k-1}, u_{k-1}) u_{k-1} + kappa2 F_{k-1}),
with one deviation from "step-(k-1) measurements only": f3 is evaluated at the trapezoid
average v_bar = (v_{k-1} + v_k)/2, F_bar = (F_{k-1} + F_k)/2 (both already measured at step k,
so still causal). f3 holds the hydraulic stiffness term -(4 beta_e A^2/Vc) v = -1.33e7 v; with
v_{k-1} alone the observer would attribute -1.33e7 * (mean v over the step - v_{k-1}), i.e.
about (K_h Ts / 2m)(F + f2 + sigma1) = 1.5e3 (F + f2 + sigma1) N/s, to sigma2 and feed that
state-dependent term back through the control: with it BSMCDO diverges (paper-mapping.md).
"""

from eha_plant.dynamics import f3, g3
from eha_plant.jit import jitable
from eha_plant.parameters import PlantParameters

from eha_observers.zoh_observer import ZOHObserver, zoh_update


@jitable
def matched_drive(k: float, p: PlantParameters, vp: float, Fp: float, v: float, F: float,
                  u_prev: float) -> float:
    """w_{k-1} of eq. (20) [N/s^2] (kappa2 = k; f3 at the trapezoid average)."""
    return -k * (f3(0.5 * (vp + v), 0.5 * (Fp + F), p) + g3(Fp, u_prev, p) * u_prev
                 + k * Fp)


@jitable
def matched_step(k: float, p: PlantParameters, a: float, b: float, first: bool, chi: float,
                 vp: float, Fp: float, v: float, F: float,
                 u_prev: float) -> tuple[float, bool, float, float, float]:
    """(sigma2_hat_k [N/s], first, chi_k, v_k, F_k): one update of eq. (20), x = F."""
    est, chi = zoh_update(a, b, k, first, chi, F, matched_drive(k, p, vp, Fp, v, F, u_prev))
    return est, False, chi, v, F


class MatchedObserver(ZOHObserver):
    """``update(v_k, F_k, u_prev)`` -> sigma2_hat_k [N/s] (matched disturbance plus the
    leakage bias fault); kappa2 [1/s] is the bandwidth."""

    name = 'matched observer'
    STEP = staticmethod(matched_step)
    INPUT = 'u'                    # u_{k-1} of /eha/force_loop/command
