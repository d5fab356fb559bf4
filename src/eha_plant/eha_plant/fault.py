"""Internal leakage fault, eq. (5)-(6).

upsilon = Cf(t) sqrt(|P_L|) sign(P_L);  Cf(t) = 0 for t < T0, (1 - exp(-alpha (t - T0))) Cf0 after.
"""

import math


class LeakageFault:
    def __init__(self, cf0, alpha, t0=None):
        cf0 = float(cf0)
        alpha = float(alpha)
        if not math.isfinite(cf0) or cf0 < 0.0:
            raise ValueError(f'fault cf0 must be finite and >= 0, got {cf0!r}')
        if not math.isfinite(alpha) or alpha <= 0.0:
            raise ValueError(f'fault alpha must be finite and > 0, got {alpha!r}')
        self.cf0 = cf0
        self.alpha = alpha
        self._t0 = None
        if t0 is not None:
            self.start(t0)

    @property
    def t0(self):
        return self._t0

    @property
    def active(self):
        """True once a start time is set (the fault may still lie in the future)."""
        return self._t0 is not None

    def start(self, t):
        t = float(t)
        if not math.isfinite(t) or t < 0.0:
            raise ValueError(f'fault start time must be finite and >= 0, got {t!r}')
        self._t0 = t

    def clear(self):
        self._t0 = None

    def cf(self, t):
        """Leakage coefficient Cf(t) [m^3/(s Pa^0.5)], eq. (6)."""
        if self._t0 is None or t < self._t0:
            return 0.0
        return (1.0 - math.exp(-self.alpha * (t - self._t0))) * self.cf0

    def kernel_args(self):
        """(cf0, alpha, t0, on) for the jitted integrator."""
        if self._t0 is None:
            return (0.0, 1.0, 0.0, 0.0)
        return (self.cf0, self.alpha, self._t0, 1.0)

    def __repr__(self):
        return f'LeakageFault(cf0={self.cf0!r}, alpha={self.alpha!r}, t0={self._t0!r})'
