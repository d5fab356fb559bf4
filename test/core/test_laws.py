"""Hand-computed checks of the position and force laws (like the actor-critic one in
test_actor_critic.py): NTSMC (eq. 11, 15, Remark 3; eha_controller.ntsmc) and the DBC and BSMCDO
baselines (Section 4.1; eha_controller.baselines). Every expected value is plain arithmetic on
literal gains (Section 4.1) and Table 1 parameters, from the formulas in the module docstrings."""

import math

import pytest
from eha_controller.baselines import BSMCDOInner, BSMCDOOuter, DBCInner, DBCOuter
from eha_controller.gains import ControllerGains
from eha_controller.ntsmc import NTSMCOuter, OuterOutput
from eha_plant.parameters import PlantParameters

G = ControllerGains()
P = PlantParameters()
TS = 1e-3
REL = 1e-12

# Section 4.1 gains and the project's choices (gains.py), Table 1 and C0 (paper-notes).
K1, GAMMA1, GAMMA2, ETA, LAM, THETA = 50.0, 20.0, 1.5, 10.0, 0.6, 0.5
ETA_S, NU, S_FLOOR, K3, K2, U_MAX = 1e-5, 0.6, 1e-2, 25.0, 20.0, 10.0
M, KB, A, BETA, KS, PS, VC, C0 = 4.5, 450.0, 4e-4, 1.25e9, 3.2e-8, 16e6, 6e-5, 5e-13


def test_literals_are_the_defaults():
    assert (G.k1, G.gamma1, G.gamma2, G.eta, G.lam, G.theta) == (K1, GAMMA1, GAMMA2, ETA,
                                                                   pytest.approx(LAM), THETA)
    assert (G.eta_s, G.nu, G.s_floor, G.k3, G.k2, G.u_max) == (ETA_S, pytest.approx(NU),
                                                               S_FLOOR, K3, K2, U_MAX)
    assert (P.m, P.kb, P.A, P.beta_e, P.ks, P.Ps, P.Vc, P.C0) == (M, KB, A, BETA, KS, PS, VC, C0)


def sgn(x):
    return (x > 0) - (x < 0)


def f3(v, F):
    return -(4 * BETA * C0 / VC) * F - (4 * BETA * A * A / VC) * v


def g3(F, w):
    """eq. (7) at sign(u) = sign(w), floored at 1e-3 g3(F = 0)."""
    c = 4 * A * BETA * KS / VC
    return max(c * math.sqrt(max(PS - sgn(w) * F / A, 0.0)), 1e-3 * c * math.sqrt(PS))


def u_of(w, F):
    return max(-U_MAX, min(U_MAX, w / g3(F, w)))


# (z, v, F, z_d, z_d', z_d'', z_d''', sigma1_hat)
TERMINAL = (0.0123, 0.031, 35.0, 0.012, 0.03, 0.2, -1.5, 4.0)       # e1 = 3e-4 > eta_s
QUADRATIC = (0.012004, 0.0298, -20.0, 0.012, 0.03, -0.1, 0.7, -2.5)  # e1 = 4e-6, |s| < floor


def _approx(x):
    return pytest.approx(x, rel=REL, abs=1e-15)


@pytest.mark.parametrize('case', [TERMINAL, QUADRATIC], ids=['terminal', 'quadratic'])
def test_ntsmc_by_hand(case):
    z, v, F, zd, zd1, zd2, zd3, d = case
    e1, e1d = z - zd, v - zd1
    a = abs(e1)
    if a > ETA_S:                                                    # eq. (11)
        phi = ETA * a ** LAM * sgn(e1)
        dphi = ETA * LAM * a ** (LAM - 1)
        ddphi = ETA * LAM * (LAM - 1) * a ** (LAM - 2) * sgn(e1)
    else:                                                            # Remark 3
        k1s = (2 - NU) * ETA_S ** (NU - 1)
        k2s = (NU - 1) * ETA_S ** (NU - 2)
        phi = ETA * (k1s * e1 + k2s * e1 * a)
        dphi = ETA * (k1s + 2 * k2s * a)
        ddphi = ETA * 2 * k2s * sgn(e1)
    s = M * e1d + phi
    f2 = -KB * v
    alpha2 = (-f2 - d + M * zd2 - dphi * e1d - GAMMA1 * s
              - GAMMA2 * abs(s) ** THETA * sgn(s) - K1 * sgn(s))      # eq. (15)
    vdot = (f2 + F + d) / M
    e1dd = vdot - zd2
    sdot = M * e1dd + dphi * e1d
    alpha2_dot = (KB * vdot + M * zd3 - ddphi * e1d ** 2 - dphi * e1dd - GAMMA1 * sdot
                  - GAMMA2 * THETA * max(abs(s), S_FLOOR) ** (THETA - 1) * sdot)
    if case is QUADRATIC:
        assert a <= ETA_S and abs(s) < S_FLOOR
    else:
        assert abs(s) > S_FLOOR
    out = NTSMCOuter(G, P, TS).step(0.0, z, v, F, (zd, zd1, zd2, zd3), d)
    assert out.e1 == _approx(e1)
    assert out.s == _approx(s)
    assert out.alpha2 == _approx(alpha2)
    assert out.alpha2_dot == _approx(alpha2_dot)


@pytest.mark.parametrize('case', [TERMINAL, QUADRATIC], ids=['terminal', 'quadratic'])
def test_dbc_outer_by_hand(case):
    z, v, F, zd, zd1, zd2, zd3, d = case
    e1, e1d = z - zd, v - zd1
    x2d = zd1 - K1 * e1
    x2d_dot = zd2 - K1 * e1d
    e2 = v - x2d
    alpha2 = M * x2d_dot + KB * v - e1 - K2 * e2                     # -f2 = kb v
    vdot = (-KB * v + F) / M                                         # no observer
    e1dd = vdot - zd2
    x2d_ddot = zd3 - K1 * e1dd
    e2d = vdot - x2d_dot
    alpha2_dot = M * x2d_ddot + KB * vdot - e1d - K2 * e2d
    outer = DBCOuter(G, P, TS)
    out = outer.step(0.0, z, v, F, (zd, zd1, zd2, zd3), d)
    assert out.e1 == _approx(e1)
    assert out.s == _approx(e2)                    # the DBC passes e2 in OuterOutput.s
    assert out.alpha2 == _approx(alpha2)
    assert out.alpha2_dot == _approx(alpha2_dot)
    assert outer.step(0.0, z, v, F, (zd, zd1, zd2, zd3), 0.0) == out   # sigma1_hat unused


@pytest.mark.parametrize('case', [TERMINAL, QUADRATIC], ids=['terminal', 'quadratic'])
def test_bsmcdo_outer_by_hand(case):
    z, v, F, zd, zd1, zd2, zd3, d = case
    e1, e1d = z - zd, v - zd1
    s = M * e1d + ETA * e1
    # s substituted: alpha2 collected by error term, alpha2_dot its time derivative term by
    # term (d/dt e1 = e1d, d/dt e1d = v' - zd2, v' = (F + d - kb v) / m, d held)
    alpha2 = M * zd2 + KB * v - d - (K1 + K2 * M) * e1d - K2 * ETA * e1
    vdot = (F + d - KB * v) / M
    alpha2_dot = M * zd3 + KB * vdot - (K1 + K2 * M) * (vdot - zd2) - K2 * ETA * e1d
    out = BSMCDOOuter(G, P, TS).step(0.0, z, v, F, (zd, zd1, zd2, zd3), d)
    assert out.e1 == _approx(e1)
    assert out.s == _approx(s)
    assert out.alpha2 == _approx(alpha2)
    assert out.alpha2_dot == _approx(alpha2_dot)


# (v, F, alpha2, alpha2_dot, coupling s or e2, sigma2_hat)
INNER = [
    (0.031, 35.0, 20.0, 3.0e3, 0.05, 1.2e4),        # w > 0
    (-0.02, -150.0, 40.0, -2.0e4, -0.3, -5.0e3),    # w < 0: g3 at sign(u) = -1
    (0.01, 6500.0, 6000.0, 1.0e5, 0.1, 0.0),        # F > A Ps: g3 floored, u saturates
]


@pytest.mark.parametrize('row', INNER)
def test_dbc_inner_by_hand(row):
    v, F, alpha2, alpha2_dot, e2, d = row
    e3 = F - alpha2
    w = alpha2_dot - f3(v, F) - K3 * e3 - e2
    inner = DBCInner(G, P, TS)
    out = inner.step(0.0, 0.01, v, F, OuterOutput(alpha2, alpha2_dot, e2, 1e-4), d)
    assert out.e3 == _approx(e3)
    assert out.u == _approx(u_of(w, F))
    assert (out.wa_norm, out.wc_norm) == (0.0, 0.0)
    assert inner.step(0.0, 0.01, v, F, OuterOutput(alpha2, alpha2_dot, e2, 1e-4), 0.0) == out


@pytest.mark.parametrize('row', INNER)
def test_bsmcdo_inner_by_hand(row):
    v, F, alpha2, alpha2_dot, s, d = row
    e3 = F - alpha2
    w = -f3(v, F) + alpha2_dot - d - K3 * e3 - s
    out = BSMCDOInner(G, P, TS).step(0.0, 0.01, v, F, OuterOutput(alpha2, alpha2_dot, s, 1e-4), d)
    assert out.e3 == _approx(e3)
    assert out.u == _approx(u_of(w, F))
    assert (out.wa_norm, out.wc_norm) == (0.0, 0.0)


def test_inner_rows_cover_both_signs_the_floor_and_saturation():
    ws = []
    for v, F, alpha2, alpha2_dot, s, d in INNER:
        ws.append((-f3(v, F) + alpha2_dot - d - K3 * (F - alpha2) - s, F))
    assert ws[0][0] > 0 > ws[1][0]
    assert all(abs(u_of(w, F)) < U_MAX for w, F in ws[:2])
    c = 4 * A * BETA * KS / VC
    w, F = ws[2]
    assert w > 0 and c * math.sqrt(max(PS - F / A, 0.0)) < 1e-3 * c * math.sqrt(PS)
    assert u_of(w, F) == U_MAX
