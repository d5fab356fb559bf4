"""Mismatched disturbance observer, eq. (13) with the mass m inserted (paper-notes section 2).

    sigma1_hat = chi1 + kappa1 m v
    chi1'      = -kappa1 chi1 - kappa1 (f2 + F + kappa1 m v) + s

Discretisation (architecture.md section 2): at step k, chi is advanced from t_{k-1} to t_k with
the step-(k-1) measurements (v, F) and the given s_{k-1}, all held over the period, using the
exact zero-order-hold solution of the linear part:
    chi_k = a chi_{k-1} + (1 - a)/kappa1 * w_{k-1},  a = exp(-kappa1 Ts),
    w = -kappa1 (f2(v) + F + kappa1 m v) + s.
The output is sigma1_hat_k = chi_k + kappa1 m v_k. The first update sets chi so that the
estimate is 0 (chi_0 = -kappa1 m v_0).
"""

import math

from eha_plant.dynamics import f2


def _finite(*xs):
    return all(math.isfinite(x) for x in xs)


class MismatchedObserver:
    def __init__(self, kappa1, params, Ts):
        Ts = float(Ts)
        if not math.isfinite(Ts) or Ts <= 0.0:
            raise ValueError(f'Ts must be finite and > 0, got {Ts!r}')
        self.Ts = Ts
        self.retune(kappa1, params)
        self.reset()

    def retune(self, kappa1, params=None):
        """Change the gain (and the nominal model) keeping the observer's state; the next
        update uses them. Raises ValueError (and changes nothing) for a bad gain."""
        kappa1 = float(kappa1)
        if not math.isfinite(kappa1) or kappa1 <= 0.0:
            raise ValueError(f'kappa1 must be finite and > 0, got {kappa1!r}')
        self.kappa1 = kappa1
        if params is not None:
            self.params = params
        self._a = math.exp(-kappa1 * self.Ts)
        self._b = (1.0 - self._a) / kappa1

    def reset(self):
        self.chi = None
        self._prev = None  # (v, F) of step k-1
        self.estimate = 0.0

    def update(self, v, F, s_prev):
        """sigma1_hat_k from (v_k, F_k) and s_{k-1}; raises ValueError on non-finite input."""
        v, F, s_prev = float(v), float(F), float(s_prev)
        if not _finite(v, F, s_prev):
            raise ValueError('mismatched observer: non-finite input')
        k, m = self.kappa1, self.params.m
        if self.chi is None:
            chi = -k * m * v
        else:
            vp, Fp = self._prev
            w = -k * (f2(vp, self.params) + Fp + k * m * vp) + s_prev
            chi = self._a * self.chi + self._b * w
        self.chi = chi
        self._prev = (v, F)
        self.estimate = chi + k * m * v
        return self.estimate
