"""EHA physical parameters: Table 1 of Phan & Ahn (2022) plus the leakage coefficient C0.

SI units: Pa, m^3/s, m, kg, N s/m. The paper gives no C0; the project fixes
C0 = 5e-13 m^3/(s Pa) (paper-notes section 4).
"""

import math
from dataclasses import dataclass, fields
from typing import NamedTuple


@dataclass(frozen=True)
class PlantParameters:
    beta_e: float = 1.25e9  # effective bulk modulus [Pa]
    ks: float = 3.2e-8  # valve flow gain [m^3/s/V/Pa^0.5]
    kb: float = 450.0  # viscous friction [N s/m]
    m: float = 4.5  # moving mass [kg]
    A: float = 4e-4  # piston area [m^2]
    Ps: float = 16e6  # supply pressure [Pa]
    Vc: float = 6e-5  # chamber volume [m^3]
    Pr: float = 0.1e6  # return pressure [Pa] (eq. 2 never uses it)
    C0: float = 5e-13  # internal leakage coefficient [m^3/(s Pa)]

    def validate(self) -> 'PlantParameters':
        """Raise ValueError naming the first field that is non-finite or not positive."""
        for f in fields(self):
            value = getattr(self, f.name)
            try:
                x = float(value)
            except (TypeError, ValueError):
                raise ValueError(
                    f'plant parameter {f.name} must be a number, got {value!r}') from None
            if not math.isfinite(x) or x <= 0.0:
                raise ValueError(f'plant parameter {f.name} must be finite and > 0, got {value!r}')
        return self

    @property
    def hydraulic_stiffness(self) -> float:
        """4 beta_e A^2 / Vc [N/m]."""
        return 4.0 * self.beta_e * self.A ** 2 / self.Vc


class KernelParams(NamedTuple):
    """The plant's parameters inside the integration kernels (in eha_plant.dynamics.Model)."""

    beta_e: float
    ks: float
    kb: float
    m: float
    A: float
    Ps: float
    Vc: float
    C0: float
