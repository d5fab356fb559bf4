"""Baseline controllers of Section 4.1, each split into an outer and an inner part.

The scraped paper lost every minus sign; the signs below are those of standard backstepping
(each decision is listed in docs/paper-mapping.md).

DBC (direct backstepping, no observers), ref. [41]:
    e1 = z - z_d;  x2d = z_d' - k1 e1;  e2 = v - x2d
    alpha2 = m x2d' - f2 - e1 - k2 e2                 (zeta_3d)
    u = (1/g3) (alpha2_dot - f3 - k3 e3 - e2)
BSMCDO (backstepping sliding mode with both DOs), ref. [42]:
    s = m e1' + eta e1
    alpha2 = -k1 e1' + m z_d'' - f2 - k2 s - sigma1_hat
    u = (1/g3) (-f3 + alpha2_dot - sigma2_hat - k3 e3 - s)
k2 = gamma1 (Section 4.1). The outer parts pass their coupling variable (e2 for the DBC, s for
BSMCDO) in OuterOutput.s. alpha2_dot is analytic with v' from the model (plus sigma1_hat for
BSMCDO, held constant).
"""

from collections.abc import Iterable, Sequence
from typing import Any

from eha_plant.dynamics import f3
from eha_plant.jit import JitStep, jitable
from eha_plant.parameters import PlantParameters

from eha_controller.actor_critic import InnerOutput, input_gain, saturate
from eha_controller.gains import ControllerGains
from eha_controller.ntsmc import OUTER_FIELDS, REF, OuterOutput, check_finite, outer_inputs


@jitable
def dbc_outer(g: ControllerGains, p: PlantParameters, z: float, v: float, F: float, zd: float,
              zd1: float, zd2: float, zd3: float) -> tuple[float, float, float, float]:
    """DBC position loop: (alpha2 [N], alpha2_dot [N/s], e2 [m/s], e1 [m])."""
    m, kb, k1, k2 = p.m, p.kb, g.k1, g.gamma1          # k2 = gamma1 (Section 4.1)
    e1 = z - zd
    e1d = v - zd1
    x2d = zd1 - k1 * e1
    x2d_dot = zd2 - k1 * e1d
    e2 = v - x2d
    alpha2 = m * x2d_dot + kb * v - e1 - k2 * e2
    vdot = (-kb * v + F) / m  # no observer: the model only
    e1dd = vdot - zd2
    x2d_ddot = zd3 - k1 * e1dd
    e2d = vdot - x2d_dot
    alpha2_dot = m * x2d_ddot + kb * vdot - e1d - k2 * e2d
    return alpha2, alpha2_dot, e2, e1


@jitable
def dbc_inner(g: ControllerGains, p: PlantParameters, v: float, F: float, alpha2: float,
              alpha2_dot: float, e2: float) -> tuple[float, float]:
    """DBC force loop: (u [V], e3 [N])."""
    e3 = F - alpha2
    w = alpha2_dot - f3(v, F, p) - g.k3 * e3 - e2
    return saturate(w / input_gain(F, w, p), g.u_max), e3


@jitable
def bsmcdo_outer(g: ControllerGains, p: PlantParameters, z: float, v: float, F: float, d: float,
                 zd: float, zd1: float, zd2: float,
                 zd3: float) -> tuple[float, float, float, float]:
    """BSMCDO position loop with sigma1_hat = d [N]: (alpha2, alpha2_dot, s, e1)."""
    m, kb, k1, k2, eta = p.m, p.kb, g.k1, g.gamma1, g.eta
    e1 = z - zd
    e1d = v - zd1
    s = m * e1d + eta * e1
    alpha2 = -k1 * e1d + m * zd2 + kb * v - k2 * s - d
    vdot = (-kb * v + F + d) / m
    e1dd = vdot - zd2
    sdot = m * e1dd + eta * e1d
    alpha2_dot = -k1 * e1dd + m * zd3 + kb * vdot - k2 * sdot
    return alpha2, alpha2_dot, s, e1


@jitable
def bsmcdo_inner(g: ControllerGains, p: PlantParameters, v: float, F: float, d: float,
                 alpha2: float, alpha2_dot: float, s: float) -> tuple[float, float]:
    """BSMCDO force loop with sigma2_hat = d [N/s]: (u [V], e3 [N])."""
    e3 = F - alpha2
    w = -f3(v, F, p) + alpha2_dot - d - g.k3 * e3 - s
    return saturate(w / input_gain(F, w, p), g.u_max), e3


class _Base:
    def __init__(self, gains: ControllerGains, params: PlantParameters, Ts: float) -> None:
        self.gains = gains.validate()
        self.params = params
        self.Ts = float(Ts)

    def reset(self) -> None:
        pass

    def _params(self) -> dict[str, Any]:
        """The parameters every law's jitted step reads (eha_plant.jit.JitStep)."""
        return {'gains': self.gains, 'params': self.params, 'Ts': self.Ts}


class DBCOuter(_Base):
    def step(self, t: float, z: float, v: float, F: float, ref: Iterable[float],
             sigma1_hat_prev: float) -> OuterOutput:
        z, v, F, _, zd, zd1, zd2, zd3 = outer_inputs('DBC position loop', t, z, v, F, ref,
                                                      sigma1_hat_prev)
        return OuterOutput(*dbc_outer(self.gains, self.params, z, v, F, zd, zd1, zd2, zd3))

    def jit_law(self) -> JitStep:
        return JitStep(dbc_outer, ('gains', 'params', 'z', 'v', 'F', *REF), OUTER_FIELDS,
                       params=self._params())


class DBCInner(_Base):
    def step(self, t: float, z: float, v: float, F: float, outer_prev: Sequence[float],
             sigma2_hat_prev: float) -> InnerOutput:
        alpha2, alpha2_dot, e2 = (float(x) for x in outer_prev[:3])
        z, v, F = float(z), float(v), float(F)
        check_finite('DBC force loop', t, z, v, F, float(sigma2_hat_prev), alpha2, alpha2_dot, e2)
        u, e3 = dbc_inner(self.gains, self.params, v, F, alpha2, alpha2_dot, e2)
        return InnerOutput(u, e3, 0.0, 0.0)

    def jit_law(self) -> JitStep:
        return JitStep(dbc_inner, ('gains', 'params', 'v', 'F', 'alpha2', 'alpha2_dot', 's'),
                       ('u', 'e3'), params=self._params())


class BSMCDOOuter(_Base):
    def step(self, t: float, z: float, v: float, F: float, ref: Iterable[float],
             sigma1_hat_prev: float) -> OuterOutput:
        z, v, F, d, zd, zd1, zd2, zd3 = outer_inputs('BSMCDO position loop', t, z, v, F, ref,
                                                      sigma1_hat_prev)
        return OuterOutput(*bsmcdo_outer(self.gains, self.params, z, v, F, d,
                                         zd, zd1, zd2, zd3))

    def jit_law(self) -> JitStep:
        return JitStep(bsmcdo_outer, ('gains', 'params', 'z', 'v', 'F', 'sigma1_hat', *REF),
                       OUTER_FIELDS, params=self._params())


class BSMCDOInner(_Base):
    def step(self, t: float, z: float, v: float, F: float, outer_prev: Sequence[float],
             sigma2_hat_prev: float) -> InnerOutput:
        alpha2, alpha2_dot, s = (float(x) for x in outer_prev[:3])
        z, v, F, d = float(z), float(v), float(F), float(sigma2_hat_prev)
        check_finite('BSMCDO force loop', t, z, v, F, d, alpha2, alpha2_dot, s)
        u, e3 = bsmcdo_inner(self.gains, self.params, v, F, d, alpha2, alpha2_dot, s)
        return InnerOutput(u, e3, 0.0, 0.0)

    def jit_law(self) -> JitStep:
        return JitStep(bsmcdo_inner, ('gains', 'params', 'v', 'F', 'sigma2_hat', 'alpha2',
                                      'alpha2_dot', 's'), ('u', 'e3'), params=self._params())
