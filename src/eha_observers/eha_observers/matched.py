"""Matched disturbance observer, eq. (20) (paper-notes section 2).

    sigma2_hat = chi2 + kappa2 F
    chi2'      = -kappa2 chi2 - kappa2 (f3 + g3 u + kappa2 F)

Discretisation (architecture.md section 2): at step k, chi is advanced from t_{k-1} to t_k with
the step-(k-1) measurements (v, F) and the given u_{k-1} (the input the plant held over
[t_{k-1}, t_k]), using the exact zero-order-hold solution of the linear part:
    chi_k = a chi_{k-1} + (1 - a)/kappa2 * w,  a = exp(-kappa2 Ts),
    w = -kappa2 (f3(v_bar, F_bar) + g3(F_{k-1}, u_{k-1}) u_{k-1} + kappa2 F_{k-1}),
with one deviation from "step-(k-1) measurements only": f3 is evaluated at the trapezoid
average v_bar = (v_{k-1} + v_k)/2, F_bar = (F_{k-1} + F_k)/2 (both already measured at step k,
so still causal). f3 holds the hydraulic stiffness term -(4 beta_e A^2/Vc) v = -1.33e7 v; with
v_{k-1} alone the observer would attribute -1.33e7 * (mean v over the step - v_{k-1}), i.e.
about (K_h Ts / 2m)(F + f2 + sigma1) = 1.5e3 (F + f2 + sigma1) N/s, to sigma2 and feed that
state-dependent term back through the control: with it BSMCDO diverges (paper-mapping.md).
The output is sigma2_hat_k = chi_k + kappa2 F_k; the first update sets chi_0 = -kappa2 F_0.
"""

import math

from eha_plant.dynamics import f3, g3


class MatchedObserver:
    def __init__(self, kappa2, params, Ts):
        Ts = float(Ts)
        if not math.isfinite(Ts) or Ts <= 0.0:
            raise ValueError(f'Ts must be finite and > 0, got {Ts!r}')
        self.Ts = Ts
        self.retune(kappa2, params)
        self.reset()

    def retune(self, kappa2, params=None):
        """Change the gain (and the nominal model) keeping the observer's state; the next
        update uses them. Raises ValueError (and changes nothing) for a bad gain."""
        kappa2 = float(kappa2)
        if not math.isfinite(kappa2) or kappa2 <= 0.0:
            raise ValueError(f'kappa2 must be finite and > 0, got {kappa2!r}')
        self.kappa2 = kappa2
        if params is not None:
            self.params = params
        self._a = math.exp(-kappa2 * self.Ts)
        self._b = (1.0 - self._a) / kappa2

    def reset(self):
        self.chi = None
        self._prev = None  # (v, F) of step k-1
        self.estimate = 0.0

    def update(self, v, F, u_prev):
        """sigma2_hat_k from (v_k, F_k) and u_{k-1}; raises ValueError on non-finite input."""
        v, F, u_prev = float(v), float(F), float(u_prev)
        if not (math.isfinite(v) and math.isfinite(F) and math.isfinite(u_prev)):
            raise ValueError('matched observer: non-finite input')
        k, p = self.kappa2, self.params
        if self.chi is None:
            chi = -k * F
        else:
            vp, Fp = self._prev
            w = -k * (f3(0.5 * (vp + v), 0.5 * (Fp + F), p) + g3(Fp, u_prev, p) * u_prev
                      + k * Fp)
            chi = self._a * self.chi + self._b * w
        self.chi = chi
        self._prev = (v, F)
        self.estimate = chi + k * F
        return self.estimate
