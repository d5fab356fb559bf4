"""Lumped disturbances of the canonical scenarios (paper-notes section 4).

sigma1(t, v) = -friction_amp tanh(v / friction_vel) + load_amp sin(omega t)   [N]
q_Le(t)      = leak_amp sin(omega t)                                          [m^3/s]
"""

import math
from dataclasses import dataclass

from eha_plant.jit import jitable


@jitable
def lumped(t: float, v: float, fa: float, fv: float, la: float, qa: float,
           w: float) -> tuple[float, float]:
    """(sigma1 [N], q_Le [m^3/s]) at t [s], v [m/s] from the amplitudes of
    :meth:`LumpedDisturbance.kernel_args` (one sin(omega t) for both)."""
    sw = math.sin(w * t)
    return -fa * math.tanh(v / fv) + la * sw, qa * sw


@dataclass(frozen=True)
class LumpedDisturbance:
    friction_amp: float = 5.0  # [N]
    friction_vel: float = 0.002  # [m/s]
    load_amp: float = 10.0  # [N]
    leak_amp: float = 1e-8  # [m^3/s]
    omega: float = math.pi  # [rad/s]
    enabled: bool = True

    def validate(self) -> 'LumpedDisturbance':
        for name in ('friction_amp', 'load_amp', 'leak_amp', 'omega'):
            x = getattr(self, name)
            if not math.isfinite(x) or x < 0.0:
                raise ValueError(f'disturbance {name} must be finite and >= 0, got {x!r}')
        if not math.isfinite(self.friction_vel) or self.friction_vel <= 0.0:
            raise ValueError(f'disturbance friction_vel must be finite and > 0, '
                             f'got {self.friction_vel!r}')
        return self

    def sigma1(self, t: float, v: float) -> float:
        """Mismatched disturbance [N] at time t [s] and velocity v [m/s]."""
        if not self.enabled:
            return 0.0
        return lumped(t, v, self.friction_amp, self.friction_vel, self.load_amp,
                      self.leak_amp, self.omega)[0]

    def q_le(self, t: float) -> float:
        """Unmodelled leakage flow [m^3/s] at time t [s]."""
        if not self.enabled:
            return 0.0
        return lumped(t, 0.0, self.friction_amp, self.friction_vel, self.load_amp,
                      self.leak_amp, self.omega)[1]

    def kernel_args(self) -> tuple[float, float, float, float, float]:
        """(friction_amp, friction_vel, load_amp, leak_amp, omega) with zeros when disabled."""
        if not self.enabled:
            return (0.0, 1.0, 0.0, 0.0, 0.0)
        return (float(self.friction_amp), float(self.friction_vel), float(self.load_amp),
                float(self.leak_amp), float(self.omega))


NO_DISTURBANCE = LumpedDisturbance(enabled=False)
