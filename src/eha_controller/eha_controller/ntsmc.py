"""Outer (position) loop of the proposed controller: NTSMC desired force, eq. (15).

    alpha2 = -f2 - sigma1_hat + m z_d'' - phi'(e1) e1' - gamma1 s - gamma2 sig(s)^theta
             - k1 sign(s)

alpha2_dot is analytic: v' from the model with the latest estimate,
v' = (f2 + F + sigma1_hat) / m, the estimate itself held (sigma1_hat' = 0), the derivative of
the discontinuous k1 sign(s) taken as 0, and |s| floored at gains.s_floor inside
d/dt sig(s)^theta = theta |s|^(theta-1) s'.
"""

import math
from collections.abc import Iterable
from typing import NamedTuple

from eha_plant.dynamics import sign
from eha_plant.jit import JitStep, jitable
from eha_plant.parameters import PlantParameters

from eha_controller.gains import ControllerGains
from eha_controller.manifold import SlidingManifold, manifold_phi


class OuterOutput(NamedTuple):
    """A position loop's output of step k (/eha/position_loop/desired_force)."""

    alpha2: float
    alpha2_dot: float
    s: float
    e1: float

ZERO_OUTER = OuterOutput(0.0, 0.0, 0.0, 0.0)
#: what a position loop's jitted law returns first (JitStep.outputs)
OUTER_FIELDS = OuterOutput._fields
#: the reference's fields (/eha/reference), as a position loop's jitted law reads them
REF = ('z_d', 'z_d_dot', 'z_d_ddot', 'z_d_dddot')


@jitable
def sig(x: float, a: float) -> float:
    """sig(x)^a = |x|^a sign(x)."""
    r: float = abs(x) ** a * sign(x)
    return r


def check_finite(where: str, *values: float) -> None:
    for x in values:
        if not math.isfinite(x):
            raise ValueError(f'{where}: non-finite input {x!r}')


def ref_values(ref: Iterable[float]) -> tuple[float, ...]:
    values = tuple(float(x) for x in ref)
    if len(values) != 4:
        raise ValueError('reference must hold (z_d, z_d_dot, z_d_ddot, z_d_dddot)')
    return values


def outer_inputs(where: str, t: float, z: float, v: float, F: float, ref: Iterable[float],
                 sigma1_hat_prev: float) -> tuple[float, float, float, float, float, float,
                                                  float, float]:
    """A position loop's inputs as floats, (z [m], v [m/s], F [N], sigma1_hat [N], z_d [m],
    z_d_dot [m/s], z_d_ddot [m/s^2], z_d_dddot [m/s^3]), each checked finite (and t [s])."""
    zd, zd1, zd2, zd3 = ref_values(ref)
    z, v, F, d = float(z), float(v), float(F), float(sigma1_hat_prev)
    check_finite(where, t, z, v, F, d, zd, zd1, zd2, zd3)
    return z, v, F, d, zd, zd1, zd2, zd3


class NTSMCOuter:
    """Position loop of the proposed controller (eq. 11, 15, Remark 3)."""

    def __init__(self, gains: ControllerGains, params: PlantParameters, Ts: float) -> None:
        self.gains = gains.validate()
        self.params = params
        self.Ts = float(Ts)
        self._manifold_key: tuple[float, ...] | None = None
        self._manifold: SlidingManifold | None = None

    @property
    def manifold(self) -> SlidingManifold:
        """The manifold phi(e1) of the current .gains (they may be replaced at run time)."""
        g = self.gains
        key = (g.eta, g.lam, g.eta_s, g.nu)
        if key != self._manifold_key:
            self._manifold = SlidingManifold(*key)
            self._manifold_key = key
        assert self._manifold is not None
        return self._manifold

    def reset(self) -> None:
        pass

    def step(self, t: float, z: float, v: float, F: float, ref: Iterable[float],
             sigma1_hat_prev: float) -> OuterOutput:
        z, v, F, d, zd, zd1, zd2, zd3 = outer_inputs('position loop', t, z, v, F, ref,
                                                      sigma1_hat_prev)
        mf = self.manifold
        return OuterOutput(*ntsmc_law(self.gains, self.params, mf.k1s, mf.k2s,
                                      z, v, F, d, zd, zd1, zd2, zd3))

    def jit_law(self) -> JitStep:
        """eq. (15) as the jitted closed loop calls it (eha_plant.jit.JitStep)."""
        mf = self.manifold
        return JitStep(ntsmc_law, ('gains', 'params', 'k1s', 'k2s', 'z', 'v', 'F', 'sigma1_hat',
                                   *REF), OUTER_FIELDS,
                       params={'gains': self.gains, 'params': self.params, 'k1s': mf.k1s,
                               'k2s': mf.k2s})


@jitable
def ntsmc_law(g: ControllerGains, p: PlantParameters, k1s: float, k2s: float, z: float, v: float,
              F: float, d: float, zd: float, zd1: float, zd2: float,
              zd3: float) -> tuple[float, float, float, float]:
    """(alpha2 [N], alpha2_dot [N/s], s [N], e1 [m]) of eq. (15) from the measured state, the
    reference and sigma1_hat_{k-1} = d [N]; k1s, k2s of Remark 3 (manifold.py)."""
    m, kb = p.m, p.kb
    e1 = z - zd
    e1d = v - zd1
    phi, dphi, ddphi = manifold_phi(e1, g.eta, g.lam, g.eta_s, k1s, k2s)
    s = m * e1d + phi
    alpha2 = (kb * v - d + m * zd2 - dphi * e1d - g.gamma1 * s
              - g.gamma2 * sig(s, g.theta) - g.k1 * sign(s))
    vdot = (-kb * v + F + d) / m
    e1dd = vdot - zd2
    sdot = m * e1dd + dphi * e1d
    pw = g.theta * max(abs(s), g.s_floor) ** (g.theta - 1.0)
    alpha2_dot = (kb * vdot + m * zd3 - ddphi * e1d * e1d - dphi * e1dd
                  - g.gamma1 * sdot - g.gamma2 * pw * sdot)
    return alpha2, alpha2_dot, s, e1
