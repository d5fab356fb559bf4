"""The form both nonlinear disturbance observers share (eq. 13 and eq. 20), discretised.

    sigma_hat = chi + kappa x,     chi' = -kappa chi + w(measurements, input)

with x the measured quantity the disturbance enters through (m v for eq. 13, F for eq. 20)
and w the model-driven term. Discretisation (architecture.md section 2): at step k, chi is
advanced from t_{k-1} to t_k with the inputs of step k-1 held over the period, by the exact
zero-order-hold solution of the linear part,

    chi_k = a chi_{k-1} + (1 - a)/kappa * w_{k-1},   a = exp(-kappa Ts),

and the output is sigma_hat_k = chi_k + kappa x_k. The first update sets chi_0 = -kappa x_0,
so the estimate starts at 0. The error then obeys the first-order law of eq. (14)/(21): the
estimate is the disturbance seen through a low-pass at kappa [1/s].
"""

import math

from eha_plant.jit import jitable


class ZOHObserver:
    """Subclasses define ``measured(v, F)`` (x) and ``drive(prev, now, u_prev)`` (w)."""

    name = 'observer'

    def __init__(self, kappa, params, Ts):
        Ts = float(Ts)
        if not math.isfinite(Ts) or Ts <= 0.0:
            raise ValueError(f'Ts must be finite and > 0, got {Ts!r}')
        self.Ts = Ts
        self.retune(kappa, params)
        self.reset()

    def retune(self, kappa, params=None):
        """Change the gain kappa [1/s] (and the nominal model) keeping the observer's state;
        the next update uses them. Raises ValueError (and changes nothing) for a bad gain."""
        kappa = float(kappa)
        if not math.isfinite(kappa) or kappa <= 0.0:
            raise ValueError(f'{self.name} gain must be finite and > 0, got {kappa!r}')
        self.kappa = kappa
        if params is not None:
            self.params = params
        self._a, self._b = zoh_coefficients(kappa, self.Ts)

    def reset(self):
        self.chi = None
        self._prev = None  # (v, F) of step k-1
        self.estimate = 0.0

    def update(self, v, F, input_prev):
        """Estimate of step k from (v_k, F_k) and the input of step k-1; ValueError on
        non-finite input (the state is then unchanged)."""
        v, F, input_prev = float(v), float(F), float(input_prev)
        if not (math.isfinite(v) and math.isfinite(F) and math.isfinite(input_prev)):
            raise ValueError(f'{self.name}: non-finite input')
        x = self.measured(v, F)
        if self.chi is None:
            chi = -self.kappa * x
        else:
            chi = zoh_chi(self._a, self._b, self.chi,
                          self.drive(self._prev, (v, F), input_prev))
        self.chi = chi
        self._prev = (v, F)
        self.estimate = zoh_estimate(chi, self.kappa, x)
        return self.estimate

    def measured(self, v, F):
        raise NotImplementedError

    def drive(self, prev, now, input_prev):
        raise NotImplementedError


def zoh_coefficients(kappa, Ts):
    """(a, b) = (exp(-kappa Ts), (1 - a) / kappa) of the zero-order-hold update."""
    a = math.exp(-kappa * Ts)
    return a, (1.0 - a) / kappa


@jitable
def zoh_chi(a, b, chi, w):
    """chi_k = a chi_{k-1} + b w_{k-1} (a = exp(-kappa Ts), b = (1 - a) / kappa)."""
    return a * chi + b * w


@jitable
def zoh_estimate(chi, kappa, x):
    """sigma_hat_k = chi_k + kappa x_k."""
    return chi + kappa * x
