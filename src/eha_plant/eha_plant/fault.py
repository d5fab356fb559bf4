"""Internal leakage fault, eq. (5)-(6).

upsilon = Cf(t) sqrt(|P_L|) sign(P_L);  Cf(t) = 0 for t < T0, (1 - exp(-alpha (t - T0))) Cf0 after.
"""

import math
from collections.abc import Mapping
from typing import Any

from eha_plant.jit import jitable


def _time(t: float, what: str) -> float:
    t = float(t)
    if not math.isfinite(t) or t < 0.0:
        raise ValueError(f'fault {what} time must be finite and >= 0, got {t!r}')
    return t


class _Onset:
    """An onset time t0 (None: not started) shared by every fault's time profile."""

    _t0: float | None = None

    @property
    def t0(self) -> float | None:
        return self._t0

    @property
    def active(self) -> bool:
        """True once an onset is set (it may lie in the future), until cleared."""
        return self._t0 is not None


class LeakageFault(_Onset):
    def __init__(self, cf0: float, alpha: float, t0: float | None = None) -> None:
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

    def start(self, t: float) -> None:
        self._t0 = _time(t, 'start')

    def clear(self) -> None:
        self._t0 = None

    def cf(self, t: float) -> float:
        """Leakage coefficient Cf(t) [m^3/(s Pa^0.5)], eq. (6)."""
        return leakage_cf(t, *self.kernel_args())

    def kernel_args(self) -> tuple[float, float, float, float]:
        """(cf0, alpha, t0, on) for the jitted integrator."""
        if self._t0 is None:
            return (0.0, 1.0, 0.0, 0.0)
        return (self.cf0, self.alpha, self._t0, 1.0)

    def __repr__(self) -> str:
        return f'LeakageFault(cf0={self.cf0!r}, alpha={self.alpha!r}, t0={self._t0!r})'


class FaultProfile(_Onset):
    """The time profile of every other fault type (eha_common.registry.PROFILE_PARAMETERS):
    level p(t) in [0, 1]: 0 before the onset t0, 1 - exp(-alpha (t - t0)) after it (eq. 6;
    alpha = 0: a step to 1), 0 again from t_clear on (when t_clear > t0)."""

    def __init__(self, alpha: float = 0.0, t0: float | None = None,
                 t_clear: float | None = None) -> None:
        self.alpha = 0.0
        self.set_alpha(alpha)
        self._t0 = None
        self.t_clear: float | None = None
        if t0 is not None:
            self.start(t0)
        if t_clear is not None:
            self.set_clear(t_clear)

    @classmethod
    def from_values(cls, values: Mapping[str, Any], prefix: str) -> 'FaultProfile':
        """From the rows ``<prefix>.alpha``, ``.t0``, ``.t_clear`` (negative: none)."""
        t0 = values[f'{prefix}.t0']
        tc = values[f'{prefix}.t_clear']
        return cls(values[f'{prefix}.alpha'], t0 if t0 >= 0 else None, tc if tc >= 0 else None)

    def set_alpha(self, alpha: float) -> None:
        alpha = float(alpha)
        if not math.isfinite(alpha) or alpha < 0.0:
            raise ValueError(f'fault alpha must be finite and >= 0, got {alpha!r}')
        self.alpha = alpha

    def set_clear(self, t: float) -> None:
        self.t_clear = _time(t, 'clearing')

    def kernel_args(self) -> tuple[float, float, float]:
        """(t0, t_clear, alpha), -1.0 for an onset or clearing time not set (the arguments
        of :func:`profile_level`)."""
        return (self._t0 if self._t0 is not None else -1.0,
                self.t_clear if self.t_clear is not None else -1.0, self.alpha)

    def on(self, t: float) -> bool:
        """True while the fault acts at t (onset reached, not cleared)."""
        t0, tc, _ = self.kernel_args()
        return profile_on(t, t0, tc)

    def start(self, t: float) -> None:
        t = self._t0 = _time(t, 'start')
        if self.t_clear is not None and self.t_clear <= t:
            self.t_clear = None

    def clear(self) -> None:
        self._t0 = None
        self.t_clear = None

    def level(self, t: float) -> float:
        """p(t) in [0, 1]."""
        return profile_level(t, *self.kernel_args())

    def __repr__(self) -> str:
        return f'FaultProfile(alpha={self.alpha!r}, t0={self._t0!r}, t_clear={self.t_clear!r})'


@jitable
def leakage_cf(t: float, cf0: float, alpha: float, t0: float, on: float) -> float:
    """Cf(t) of eq. (6) [m^3/(s Pa^0.5)] from :meth:`LeakageFault.kernel_args`: 0 before
    t0 and while not on (on = 0), (1 - exp(-alpha (t - t0))) Cf0 after."""
    if on > 0.0 and t >= t0:
        return (1.0 - math.exp(-alpha * (t - t0))) * cf0
    return 0.0


@jitable
def profile_on(t: float, t0: float, t_clear: float) -> bool:
    """FaultProfile.on with t0, t_clear as numbers (negative: not set)."""
    return t0 >= 0.0 and t >= t0 and not (t_clear >= 0.0 and t_clear > t0 and t >= t_clear)


@jitable
def profile_level(t: float, t0: float, t_clear: float, alpha: float) -> float:
    """FaultProfile.level p(t) with t0, t_clear as numbers (negative: not set)."""
    if not profile_on(t, t0, t_clear):
        return 0.0
    if alpha == 0.0:
        return 1.0
    return 1.0 - math.exp(-alpha * (t - t0))
