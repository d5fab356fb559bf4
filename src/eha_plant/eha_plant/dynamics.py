"""EHA dynamics, eq. (1)-(7), as pure functions of scalars (SI units).

State x = (z, v, F) with F = A P_L.  m v' = f2 + F + sigma1;  F' = f3 + g3 u + sigma2.
f3 drops the extra factor A printed on its first term (a typo, paper-notes section 1).

The plant integrates the same terms in flow form (eq. 2-5: :func:`valve_flow`,
:func:`leakage_flow`, :func:`f2`, :func:`force_rate`; eha_plant.plant._deriv); eq. (7) groups
them differently, so the two forms agree to rounding (test/core/test_core_physics.py).
"""

import math

from eha_plant.jit import jitable
from eha_plant.parameters import KernelParams, PlantParameters

#: the nominal parameters the terms read, SI units: PlantParameters, or the named tuple of
#: them the integration kernels pass (a jitted kernel's named tuple has the same fields)
Model = PlantParameters | KernelParams


@jitable
def sign(x: float) -> float:
    """sign(x) in {-1, 0, 1} (the one sign function of the controllers and the models)."""
    return 1.0 if x > 0.0 else (-1.0 if x < 0.0 else 0.0)


@jitable
def valve_flow(u: float, p_l: float, p: Model) -> float:
    """Load flow Q_L = ks u sqrt(Ps - sign(u) P_L), eq. (2); the sqrt argument is clamped at 0."""
    return p.ks * u * math.sqrt(max(p.Ps - sign(u) * p_l, 0.0))


@jitable
def leakage_flow(cf: float, p_l: float) -> float:
    """Fault leakage upsilon = Cf sqrt(|P_L|) sign(P_L), eq. (5)."""
    return cf * math.sqrt(abs(p_l)) * sign(p_l)


@jitable
def f2(v: float, p: Model) -> float:
    """Viscous friction force, eq. (7): f2 = -kb v [N]."""
    return -p.kb * v


@jitable
def force_rate(q_l: float, v: float, p_l: float, ups: float, q_le: float, p: Model) -> float:
    """F' = A P_L' from the load-pressure continuity, eq. (3)-(5), in flow form [N/s]:
    (4 A beta_e/Vc)(Q_L - A v - C0 P_L - upsilon + q_Le), with Q_L [m^3/s] of eq. (2)
    (:func:`valve_flow`), upsilon of eq. (5) (:func:`leakage_flow`), P_L [Pa], v [m/s]."""
    return (4.0 * p.A * p.beta_e / p.Vc) * (q_l - p.A * v - p.C0 * p_l - ups + q_le)


@jitable
def f3(v: float, F: float, p: Model) -> float:
    """Known force-rate terms, eq. (7): -(4 beta_e C0/Vc) F - (4 beta_e A^2/Vc) v [N/s]."""
    return -(4.0 * p.beta_e * p.C0 / p.Vc) * F - (4.0 * p.beta_e * p.A ** 2 / p.Vc) * v


@jitable
def g3(F: float, u: float, p: Model) -> float:
    """Input gain, eq. (7): (4 A beta_e ks/Vc) sqrt(Ps - sign(u) F/A) [(N/s)/V], clamped at 0."""
    return (4.0 * p.A * p.beta_e * p.ks / p.Vc) * math.sqrt(max(p.Ps - sign(u) * F / p.A, 0.0))


@jitable
def sigma2(q_le: float, cf: float, F: float, p: Model) -> float:
    """Matched lumped disturbance, eq. (7): (4 A beta_e/Vc)(q_Le - upsilon) [N/s]."""
    return (4.0 * p.A * p.beta_e / p.Vc) * (q_le - leakage_flow(cf, F / p.A))

