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
from typing import Any

from eha_plant.jit import JitStep, jitable
from eha_plant.parameters import PlantParameters


class ZOHObserver:
    """Subclasses define ``STEP``, their ``@jitable`` step of the form
    ``step(kappa, params, a, b, first, chi, vp, Fp, v, F, input_prev) -> (sigma_hat, first,
    chi, vp, Fp)`` (state: first, chi, the measurements (vp, Fp) of step k-1), which the
    Python update and the jitted closed loop both call (``jit_step``)."""

    name = 'observer'
    STEP: Any = None               # staticmethod of the observer's @jitable step
    INPUT = ''                     # the name of the input of step k-1 in the block table

    def __init__(self, kappa: float, params: PlantParameters, Ts: float) -> None:
        Ts = float(Ts)
        if not math.isfinite(Ts) or Ts <= 0.0:
            raise ValueError(f'Ts must be finite and > 0, got {Ts!r}')
        self.Ts = Ts
        self.retune(kappa, params)
        self.reset()

    def retune(self, kappa: float, params: PlantParameters | None = None) -> None:
        """Change the gain kappa [1/s] (and the nominal model) keeping the observer's state;
        the next update uses them. Raises ValueError (and changes nothing) for a bad gain."""
        kappa = float(kappa)
        if not math.isfinite(kappa) or kappa <= 0.0:
            raise ValueError(f'{self.name} gain must be finite and > 0, got {kappa!r}')
        self.kappa = kappa
        if params is not None:
            self.params = params
        self._a, self._b = zoh_coefficients(kappa, self.Ts)

    def reset(self) -> None:
        self.chi: float | None = None
        self._prev: tuple[float, float] | None = None  # (v, F) of step k-1
        self.estimate = 0.0

    def _state(self) -> tuple[bool, float, float, float]:
        """(first, chi, vp, Fp) as the step function takes them."""
        vp, Fp = self._prev if self._prev is not None else (0.0, 0.0)
        return self.chi is None, self.chi if self.chi is not None else 0.0, vp, Fp

    def update(self, v: float, F: float, input_prev: float) -> float:
        """Estimate of step k from (v_k, F_k) and the input of step k-1; ValueError on
        non-finite input (the state is then unchanged)."""
        v, F, input_prev = float(v), float(F), float(input_prev)
        if not (math.isfinite(v) and math.isfinite(F) and math.isfinite(input_prev)):
            raise ValueError(f'{self.name}: non-finite input')
        est, _first, chi, vp, Fp = self.STEP(self.kappa, self.params, self._a, self._b,
                                             *self._state(), v, F, input_prev)
        self.chi = chi
        self._prev = (vp, Fp)
        self.estimate = est
        return float(est)

    def jit_step(self, output: str) -> JitStep:
        """The step as the jitted closed loop calls it, from the current state; ``output``:
        the field name of the estimate."""
        first, chi, vp, Fp = self._state()
        return JitStep(self.STEP, ('kappa', 'params', 'a', 'b', 'first', 'chi', 'vp', 'Fp',
                                   'v', 'F', self.INPUT),
                       (output, 'first', 'chi', 'vp', 'Fp'),
                       params={'kappa': self.kappa, 'params': self.params, 'a': self._a,
                               'b': self._b},
                       state={'first': first, 'chi': chi, 'vp': vp, 'Fp': Fp})


def zoh_coefficients(kappa: float, Ts: float) -> tuple[float, float]:
    """(a, b) = (exp(-kappa Ts), (1 - a) / kappa) of the zero-order-hold update."""
    a = math.exp(-kappa * Ts)
    return a, (1.0 - a) / kappa


@jitable
def zoh_chi(a: float, b: float, chi: float, w: float) -> float:
    """chi_k = a chi_{k-1} + b w_{k-1} (a = exp(-kappa Ts), b = (1 - a) / kappa)."""
    return a * chi + b * w


@jitable
def zoh_estimate(chi: float, kappa: float, x: float) -> float:
    """sigma_hat_k = chi_k + kappa x_k."""
    return chi + kappa * x


@jitable
def zoh_update(a: float, b: float, kappa: float, first: bool, chi: float, x: float,
               w: float) -> tuple[float, float]:
    """(sigma_hat_k, chi_k): chi_0 = -kappa x_0 at the first update (the estimate starts at
    0), chi_k = a chi_{k-1} + b w_{k-1} after it; x = x_k, w = w_{k-1} (unused at the
    first update)."""
    chi = -kappa * x if first else zoh_chi(a, b, chi, w)
    return zoh_estimate(chi, kappa, x), chi
