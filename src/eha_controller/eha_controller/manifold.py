"""Nonsingular terminal sliding manifold, eq. (11) with Remark 3.

    s = m e1' + phi(e1)
    phi(e1) = eta sig(e1)^lambda                      for |e1| > eta_s
            = eta (k1s e1 + k2s e1 |e1|)              for |e1| <= eta_s
    k1s = (2 - nu) eta_s^(nu - 1),  k2s = (nu - 1) eta_s^(nu - 2).

With nu = lambda, phi and phi' are continuous at |e1| = eta_s. The paper also selects the
terminal branch when s_bar = 0; that set has measure zero and the terminal branch is singular
in phi' at e1 = 0, so the switch here depends on |e1| only (documented in paper-mapping.md).
"""

from eha_plant.dynamics import sign
from eha_plant.jit import jitable


@jitable
def remark3_coefficients(eta_s: float, nu: float) -> tuple[float, float]:
    """(k1s, k2s) of Remark 3."""
    return (2.0 - nu) * eta_s ** (nu - 1.0), (nu - 1.0) * eta_s ** (nu - 2.0)


@jitable
def manifold_phi(e1: float, eta: float, lam: float, eta_s: float, k1s: float,
                 k2s: float) -> tuple[float, float, float]:
    """(phi, phi', phi'') of eq. (11) / Remark 3 at e1 [m]."""
    a = abs(e1)
    sg = sign(e1)
    if a > eta_s:
        p = eta * a ** lam * sg
        dp = eta * lam * a ** (lam - 1.0)
        ddp = eta * lam * (lam - 1.0) * a ** (lam - 2.0) * sg
    else:
        p = eta * (k1s * e1 + k2s * e1 * a)
        dp = eta * (k1s + 2.0 * k2s * a)
        ddp = eta * 2.0 * k2s * sg
    return p, dp, ddp


class SlidingManifold:
    """phi(e1) of eq. (11) and its first two derivatives; the position loop
    (eha_controller.ntsmc) forms s = m e1' + phi(e1) and s'."""

    def __init__(self, eta: float, lam: float, eta_s: float, nu: float) -> None:
        self.eta = float(eta)
        self.lam = float(lam)
        self.eta_s = float(eta_s)
        self.nu = float(nu)
        self.k1s, self.k2s = remark3_coefficients(self.eta_s, self.nu)

    def phi(self, e1: float) -> tuple[float, float, float]:
        """(phi, phi', phi'') at e1."""
        return manifold_phi(e1, self.eta, self.lam, self.eta_s, self.k1s, self.k2s)
