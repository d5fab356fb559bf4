"""Inner (force) loop of the proposed controller: actor-critic optimal force control,
eq. (31)-(34), with the 1/g3 fix of eq. (33) (paper-notes section 3).

    h_i   = exp(-|x_in - mu_i|^2 / b^2),  x_in = [z/z_scale, v/v_scale, e3/e3_scale],
            mu_i = c_i (1, 1, 1), c_i evenly spaced in [centre_min, centre_max]
    wc'   = -beta_c h h^T wc                                  (32)
    wa'   = -h h^T (beta_a (wa - wc) + beta_c wc)              (34)
    u     = (1/g3) (-k3 e3 - f3 - sigma2_hat - 1/2 wa^T h [+ alpha2_dot])   (33, fixed)

Discretisation: the weights are integrated with explicit Euler at Ts. At step k the control
uses the weights w_k; then w_{k+1} = w_k + Ts * w'(h_k, w_k). wa_norm and wc_norm report the
weights used for u_k. g3 is evaluated with sign(u) = sign of the virtual input (g3 > 0) and
floored at 1e-3 g3(F=0) so that u stays finite when Ps - sign(u) P_L -> 0.
"""

from collections import namedtuple

import numpy as np
from eha_plant.dynamics import f3, g3

from eha_controller.ntsmc import check_finite

InnerOutput = namedtuple('InnerOutput', 'u e3 wa_norm wc_norm')


class RBF:
    """Gaussian RBF layer on a 3-input vector with centres on the diagonal."""

    def __init__(self, n_nodes, centre_min, centre_max, width):
        c = np.linspace(centre_min, centre_max, int(n_nodes))
        self.centres = np.repeat(c[:, None], 3, axis=1)
        self.width = float(width)

    def __call__(self, x, width=None):
        b = self.width if width is None else float(width)
        d = np.asarray(x, dtype=float)[None, :] - self.centres
        return np.exp(-np.sum(d * d, axis=1) / (b * b))


def critic_rate(h, wc, beta_c):
    """Eq. (32): wc' = -beta_c h h^T wc."""
    return -beta_c * h * float(h @ wc)


def actor_rate(h, wa, wc, beta_a, beta_c):
    """Eq. (34): wa' = -h h^T (beta_a (wa - wc) + beta_c wc)."""
    return -h * float(h @ (beta_a * (wa - wc) + beta_c * wc))


def saturate(u, u_max):
    return max(-u_max, min(u_max, u))


def input_gain(F, w, p):
    """g3 for a virtual input w = g3 u (sign(u) = sign(w)), floored at 1e-3 g3(0)."""
    return max(g3(F, w, p), 1e-3 * g3(0.0, 0.0, p))


class ActorCriticInner:
    """Force loop of the proposed controller."""

    def __init__(self, gains, params, Ts):
        self.gains = gains.validate()
        self.params = params
        self.Ts = float(Ts)
        self.rbf = RBF(gains.n_nodes, gains.centre_min, gains.centre_max, gains.width)
        self.reset()

    def reset(self):
        g = self.gains
        self.wc = np.full(g.n_nodes, float(g.wc0))
        self.wa = np.full(g.n_nodes, float(g.wa0))
        self.last_nn_term = 0.0

    def features(self, z, v, e3):
        g = self.gains
        return self.rbf((z / g.z_scale, v / g.v_scale, e3 / g.e3_scale), g.width)

    def step(self, t, z, v, F, outer_prev, sigma2_hat_prev):
        alpha2, alpha2_dot = float(outer_prev[0]), float(outer_prev[1])
        z, v, F, d = float(z), float(v), float(F), float(sigma2_hat_prev)
        check_finite('force loop', t, z, v, F, d, alpha2, alpha2_dot)
        g, p = self.gains, self.params
        e3 = F - alpha2
        wa_norm = float(np.linalg.norm(self.wa))
        wc_norm = float(np.linalg.norm(self.wc))
        w = -g.k3 * e3 - f3(v, F, p) - d
        if g.alpha2_feedforward:
            w += alpha2_dot
        if g.use_actor_critic:
            h = self.features(z, v, e3)
            nn = 0.5 * float(self.wa @ h)
            w -= nn
            self.last_nn_term = nn
            dwc = critic_rate(h, self.wc, g.beta_c)
            dwa = actor_rate(h, self.wa, self.wc, g.beta_a, g.beta_c)
            self.wc = self.wc + self.Ts * dwc
            self.wa = self.wa + self.Ts * dwa
        u = saturate(w / input_gain(F, w, p), g.u_max)
        return InnerOutput(u, e3, wa_norm, wc_norm)
