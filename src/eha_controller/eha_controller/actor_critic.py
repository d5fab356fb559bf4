"""Inner (force) loop of the proposed controller: actor-critic optimal force control,
eq. (31)-(34), with the 1/g3 fix of eq. (33) (paper-notes section 3).

    h_i   = exp(-|x_in - mu_i|^2 / b^2),  x_in = [z/z_scale, v/v_scale, e3/e3_scale],
            mu_i = c_i (1, 1, 1), c_i evenly spaced in [centre_min, centre_max]
    wc'   = -beta_c h h^T wc                                  (32)
    wa'   = -h h^T (beta_a (wa - wc) + beta_c wc)              (34)          ac_law 'printed'
    wa'   = -h h^T (beta_a (wa - wc) + beta_c wc) + (beta_e3/2) h e3       ac_law 'tracking'
    u     = (1/g3) (-k3 e3 - f3 - sigma2_hat - 1/2 wa^T h [+ alpha2_dot])   (33, fixed)

ac_law 'tracking' (an option; 'printed' is the default and unchanged). Reason: nothing in
(32), (34) depends on the tracking error, so the weights only decay along h and the network
learns nothing (docs/paper-mapping.md section 10). In the proof, V (40) holds
1/2 e3^2 + 1/2 wa~^T wa~, and e3 e3' carries the cross term -1/2 e3 wa~^T h of the NN term of
(33) (with the 1/g3 fix); (41)-(42) bound it by Young's inequality. The one added term
+(1/2) h e3 in wa' cancels it exactly instead (beta_e3 = 1; beta_e3 is its learning rate): the
certainty-equivalence gradient law of adaptive NN control. The printed terms of (34) stay and
act as a leak along h that keeps the weights bounded. Measured (docs/paper-mapping.md section
10): it does not reduce the error under model mismatch beyond the noise at any rate tried. The
e3 term goes into the actor, not the critic: with (32), (34) the actor's rest point along h is
h^T wa = (1 - beta_c/beta_a) h^T wc (-3.2 h^T wc at the paper's gains), so a critic that
learned e3 would push the actor the wrong way. The HJB residual of (36) was not used for the
critic: with the unit weights of the cost (22) in SI units, the optimal virtual-input gain is
1 1/s (e3' = w: J_e3 = 2 e3), so a critic that fits it would undo k3 = 25 1/s.

Discretisation: the weights are integrated with explicit Euler at Ts. At step k the control
uses the weights w_k; then w_{k+1} = w_k + Ts * w'(h_k, w_k). wa_norm and wc_norm report the
weights used for u_k. g3 is evaluated with sign(u) = sign of the virtual input (g3 > 0) and
floored at 1e-3 g3(F=0) so that u stays finite when Ps - sign(u) P_L -> 0.

The network update is one plain-loop kernel (sums left to right), jitted with numba like the
plant's RK4 kernel (same switch: EHA_NO_JIT=1 runs it as Python, with the same arithmetic).
"""

import math
from collections.abc import Sequence
from typing import NamedTuple

import numpy as np
import numpy.typing as npt
from eha_plant.dynamics import f3, g3
from eha_plant.jit import JitStep, jitable, njit
from eha_plant.parameters import PlantParameters

from eha_controller.gains import AC_LAWS, ControllerGains
from eha_controller.ntsmc import check_finite


class InnerOutput(NamedTuple):
    """A force loop's output of step k (/eha/force_loop/command)."""

    u: float
    e3: float
    wa_norm: float
    wc_norm: float


@jitable
def ac_law_code(name: str) -> int:
    """The kernel code of an ``ac_law`` (gains.AC_LAWS): 0 printed, 1 tracking."""
    return 1 if name == 'tracking' else 0


#: kernel code of each ac_law
AC_LAW_CODES = {name: ac_law_code(name) for name in AC_LAWS}


def _network(wa: npt.NDArray[np.float64], wc: npt.NDArray[np.float64],
             centres: npt.NDArray[np.float64], x0: float, x1: float, x2: float, bb: float,
             Ts: float, beta_a: float, beta_c: float, law: int = 0, beta_e3: float = 0.0,
             e3: float = 0.0) -> tuple[float, npt.NDArray[np.float64], npt.NDArray[np.float64]]:
    """(1/2 wa^T h, wa_next, wc_next): the NN term at x_in = (x0, x1, x2), eq. (29), (33),
    and one Euler step of eq. (32) and (34); law 1 (ac_law 'tracking') adds (beta_e3/2) h e3
    to eq. (34), e3 the force error [N]. law 0 runs the printed laws' arithmetic as before."""
    n = wa.shape[0]
    h = np.empty(n)
    nn = 0.0
    hwc = 0.0
    mix = 0.0
    for i in range(n):
        d0 = x0 - centres[i]
        d1 = x1 - centres[i]
        d2 = x2 - centres[i]
        h[i] = math.exp(-(d0 * d0 + d1 * d1 + d2 * d2) / bb)          # eq. (29)
        nn += wa[i] * h[i]
        hwc += h[i] * wc[i]
        mix += h[i] * (beta_a * (wa[i] - wc[i]) + beta_c * wc[i])
    wa_next = np.empty(n)
    wc_next = np.empty(n)
    for i in range(n):
        wc_next[i] = wc[i] + Ts * (-beta_c * h[i] * hwc)                # eq. (32)
        if law == 1:
            wa_next[i] = wa[i] + Ts * (-h[i] * mix + 0.5 * beta_e3 * h[i] * e3)
        else:
            wa_next[i] = wa[i] + Ts * (-h[i] * mix)                     # eq. (34)
    return 0.5 * nn, wa_next, wc_next


_network = njit(cache=True)(_network)


@jitable
def saturate(u: float, u_max: float) -> float:
    return max(-u_max, min(u_max, u))


@jitable
def input_gain(F: float, w: float, p: PlantParameters) -> float:
    """g3 for a virtual input w = g3 u (sign(u) = sign(w)), floored at 1e-3 g3(0)."""
    return max(g3(F, w, p), 1e-3 * g3(0.0, 0.0, p))


class ActorCriticInner:
    """Force loop of the proposed controller."""

    def __init__(self, gains: ControllerGains, params: PlantParameters, Ts: float) -> None:
        self.gains = gains.validate()
        self.params = params
        self.Ts = float(Ts)
        # RBF centres c_i, fixed at construction (n_nodes and the span are read-only at run time)
        self.centres = np.linspace(gains.centre_min, gains.centre_max, int(gains.n_nodes))
        self.reset()

    def reset(self) -> None:
        g = self.gains
        self.wc = np.full(g.n_nodes, float(g.wc0))
        self.wa = np.full(g.n_nodes, float(g.wa0))

    def step(self, t: float, z: float, v: float, F: float, outer_prev: Sequence[float],
             sigma2_hat_prev: float) -> InnerOutput:
        alpha2, alpha2_dot = float(outer_prev[0]), float(outer_prev[1])
        z, v, F, d = float(z), float(v), float(F), float(sigma2_hat_prev)
        check_finite('force loop', t, z, v, F, d, alpha2, alpha2_dot)
        g = self.gains
        wa = np.ascontiguousarray(self.wa, dtype=float)
        wc = np.ascontiguousarray(self.wc, dtype=float)
        # |w| as np.linalg.norm computes it (BLAS dot, then sqrt)
        wa_norm = math.sqrt(wa.dot(wa))
        wc_norm = math.sqrt(wc.dot(wc))
        if g.use_actor_critic and (wa.shape != self.centres.shape
                                   or wc.shape != self.centres.shape):
            raise ValueError(f'force loop: {wa.size} actor and {wc.size} critic weights '
                             f'for {self.centres.size} RBF nodes')
        u, e3, self.wa, self.wc = actor_critic_law(g, self.params, self.Ts, z, v, F, d,
                                                   alpha2, alpha2_dot, wa, wc, self.centres)
        return InnerOutput(u, e3, wa_norm, wc_norm)

    def jit_law(self) -> JitStep:
        """eq. (31)-(34) as the jitted closed loop calls it (the weights: its state)."""
        return JitStep(actor_critic_law, ('gains', 'params', 'Ts', 'z', 'v', 'F', 'sigma2_hat',
                                          'alpha2', 'alpha2_dot', 'wa', 'wc', 'centres'),
                       ('u', 'e3', 'wa', 'wc'),
                       params={'gains': self.gains, 'params': self.params, 'Ts': self.Ts,
                               'centres': np.ascontiguousarray(self.centres, dtype=float)},
                       state={'wa': np.array(self.wa, dtype=float),
                              'wc': np.array(self.wc, dtype=float)})


@jitable
def actor_critic_law(g: ControllerGains, p: PlantParameters, Ts: float, z: float, v: float,
                     F: float, d: float, alpha2: float, alpha2_dot: float,
                     wa: npt.NDArray[np.float64], wc: npt.NDArray[np.float64],
                     centres: npt.NDArray[np.float64]
                    ) -> tuple[float, float, npt.NDArray[np.float64], npt.NDArray[np.float64]]:
    """(u [V], e3 [N], wa_next, wc_next): eq. (33) with the weights w_k and one Euler step
    of eq. (32), (34); d = sigma2_hat_{k-1} [N/s]."""
    e3 = F - alpha2
    w = -g.k3 * e3 - f3(v, F, p) - d
    if g.alpha2_feedforward:
        w += alpha2_dot
    if g.use_actor_critic:
        nn, wa, wc = _network(wa, wc, centres, z / g.z_scale, v / g.v_scale, e3 / g.e3_scale,
                              g.width * g.width, Ts, g.beta_a, g.beta_c, ac_law_code(g.ac_law),
                              g.beta_e3, e3)
        w -= nn
    return saturate(w / input_gain(F, w, p), g.u_max), e3, wa, wc
