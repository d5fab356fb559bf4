"""The robust practitioner's baseline ``adrc``: linear active disturbance rejection control of
the position (Gao 2003, *Scaling and bandwidth-parameterization based controller tuning*,
ACC; Han 2009, *From PID to active disturbance rejection control*, IEEE TIE 56(3)),
cascaded over the PI force loop of ``pidff`` (eha_controller.pidff). docs/paper-mapping.md
section 11.

The position loop sees the piston as z'' = f + b0 alpha2, b0 = 1/m (nominal mass); f, the
total disturbance, lumps friction, sigma1, the force loop's lag and every model error. A
third-order linear extended state observer (LESO) on the measured position estimates
x = (z, z', f) [m, m/s, m/s^2]; bandwidth parametrisation (Gao 2003), observer poles all at
-w_o, controller poles both at -w_c:
    L = (3 w_o, 3 w_o^2, w_o^3),   kp = w_c^2,   kd = 2 w_c
LESO (continuous), eps = z - x1:
    x1' = x2 + 3 w_o eps,  x2' = x3 + b0 alpha2 + 3 w_o^2 eps,  x3' = w_o^3 eps
control law (the standard one, with the reference's derivatives as feedforward):
    u0 = kp (z_d - x1) + kd (z_d' - x2) + z_d'',   alpha2 = (u0 - x3) / b0            [N]
    alpha2_dot = (kp (z_d' - x1') + kd (z_d'' - x2') + z_d''' - x3') / b0 with x' the LESO
                 right-hand sides above (the force loop's feedforward)
Discretisation at Ts (forward Euler, as Gao 2003; stable for w_o Ts < 2, the class refuses
w_o Ts >= 1): step k controls with x_k (the prediction from y_{k-1}), then
x_{k+1} = x_k + Ts x'(x_k, z_k, alpha2_k). At the first step the state starts at
(z_0, 0, 0) from the first measurement. OuterOutput.s carries x2 - z_d' (estimated velocity
error). The laws do not use the disturbance observers (they receive 0).
"""

from collections.abc import Iterable

from eha_plant.jit import JitStep, jitable
from eha_plant.parameters import PlantParameters

from eha_controller.gains import ControllerGains
from eha_controller.ntsmc import OUTER_FIELDS, REF, OuterOutput, outer_inputs
from eha_controller.pidff import StatefulLaw


@jitable
def leso_step(wo: float, b0: float, Ts: float, x1: float, x2: float, x3: float, z: float,
              u: float) -> tuple[float, float, float]:
    """One forward-Euler step of the third-order LESO from (x1, x2, x3) with measurement z [m]
    and input u (here alpha2 [N], b0 = 1/m): (x1, x2, x3) at k+1."""
    eps = z - x1
    return (x1 + Ts * (x2 + 3.0 * wo * eps),
            x2 + Ts * (x3 + b0 * u + 3.0 * wo * wo * eps),
            x3 + Ts * (wo * wo * wo * eps))


@jitable
def adrc_outer(g: ControllerGains, p: PlantParameters, Ts: float, first: bool, x1: float, x2: float,
               x3: float, z: float, zd: float, zd1: float, zd2: float,
               zd3: float) -> tuple[float, float, float, float, bool, float, float, float]:
    """(alpha2 [N], alpha2_dot [N/s], x2 - z_d' [m/s], e1 [m], first, x1, x2, x3 at k+1) of
    the LESO state (x1, x2, x3) and y_k; ``first``: start the state at (z, 0, 0) (False at
    k+1)."""
    if first:
        x1, x2, x3 = z, 0.0, 0.0
    wo, wc, m = g.adrc_wo, g.adrc_wc, p.m
    b0 = 1.0 / m
    kp, kd = wc * wc, 2.0 * wc
    u0 = kp * (zd - x1) + kd * (zd1 - x2) + zd2
    a = (u0 - x3) * m
    eps = z - x1
    x1d = x2 + 3.0 * wo * eps
    x2d = x3 + b0 * a + 3.0 * wo * wo * eps
    x3d = wo * wo * wo * eps
    a_dot = (kp * (zd1 - x1d) + kd * (zd2 - x2d) + zd3 - x3d) * m
    n1, n2, n3 = leso_step(wo, b0, Ts, x1, x2, x3, z, a)
    return a, a_dot, x2 - zd1, z - zd, False, n1, n2, n3


class ADRCOuter(StatefulLaw):
    """Position loop of ``adrc``: LESO + PD with bandwidth parametrisation -> alpha2."""

    def __init__(self, gains: ControllerGains, params: PlantParameters, Ts: float) -> None:
        if gains.adrc_wo * float(Ts) >= 1.0:
            raise ValueError(f'gain adrc_wo must be < 1/Ts = {1.0 / float(Ts):g} rad/s (the '
                             f'Euler LESO), got {gains.adrc_wo!r}')
        super().__init__(gains, params, Ts)

    def reset(self) -> None:
        self.x = (0.0, 0.0, 0.0)   # LESO state (z [m], z' [m/s], f [m/s^2])
        self.first = True

    def step(self, t: float, z: float, v: float, F: float, ref: Iterable[float],
             sigma1_hat_prev: float) -> OuterOutput:
        z, v, F, _, zd, zd1, zd2, zd3 = outer_inputs('ADRC position loop', t, z, v, F, ref,
                                                      sigma1_hat_prev)
        a, a_dot, s, e1, self.first, x1, x2, x3 = adrc_outer(
            self.gains, self.params, self.Ts, self.first, *self.x, z, zd, zd1, zd2, zd3)
        self.x = (x1, x2, x3)
        return OuterOutput(a, a_dot, s, e1)

    def jit_law(self) -> JitStep:
        x1, x2, x3 = self.x
        return JitStep(adrc_outer, ('gains', 'params', 'Ts', 'first', 'x1', 'x2', 'x3', 'z',
                                    *REF), (*OUTER_FIELDS, 'first', 'x1', 'x2', 'x3'),
                       params=self._params(),
                       state={'first': self.first, 'x1': x1, 'x2': x2, 'x3': x3})
