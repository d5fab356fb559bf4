import pytest
from eha_controller.gains import ControllerGains
from eha_controller.manifold import SlidingManifold
from eha_controller.trajectory import make_trajectory

G = ControllerGains()
M = SlidingManifold(G.eta, G.lam, G.eta_s, G.nu)
MASS = 4.5


@pytest.mark.parametrize('e1', [3e-5, -2e-4, 1e-3, 4e-6, -7e-6, 5e-7])
def test_phi_derivatives_vs_finite_differences(e1):
    assert (abs(e1) > G.eta_s) == (abs(e1) > 1e-5)
    h = abs(e1) * 1e-4
    p, dp, ddp = M.phi(e1)
    fd1 = (M.phi(e1 + h)[0] - M.phi(e1 - h)[0]) / (2 * h)
    fd2 = (M.phi(e1 + h)[1] - M.phi(e1 - h)[1]) / (2 * h)
    assert dp == pytest.approx(fd1, rel=1e-6)
    assert ddp == pytest.approx(fd2, rel=1e-4)


def test_branches_join_c1_at_eta_s():
    a, b = G.eta_s * (1 - 1e-9), G.eta_s * (1 + 1e-9)
    pa, dpa, _ = M.phi(a)
    pb, dpb, _ = M.phi(b)
    assert pa == pytest.approx(pb, rel=1e-6)
    assert dpa == pytest.approx(dpb, rel=1e-6)
    assert M.phi(0.0)[1] == pytest.approx(G.eta * M.k1s)  # finite slope: nonsingular


@pytest.mark.parametrize('scale', [1e-3, 5e-6])  # terminal and quadratic branches
def test_s_dot_vs_finite_differences(scale):
    # e1(t) = scale sin(3 t) + scale/3, along which |e1| stays in one branch near t = 0.4
    import math

    def e(t):
        return scale * math.sin(3 * t) + scale / 3, 3 * scale * math.cos(3 * t), \
            -9 * scale * math.sin(3 * t)
    def s(e1, e1d):                     # s = m e1' + phi(e1), as the position loop forms it
        return MASS * e1d + M.phi(e1)[0]

    t, h = 0.4, 1e-6
    e1, e1d, e1dd = e(t)
    fd = (s(*e(t + h)[:2]) - s(*e(t - h)[:2])) / (2 * h)
    s_dot = MASS * e1dd + M.phi(e1)[1] * e1d   # s' = m e1'' + phi'(e1) e1'
    assert s_dot == pytest.approx(fd, rel=1e-5)


@pytest.mark.parametrize('name', ['vfs', 'ramp'])
def test_trajectory_derivatives(name):
    tr = make_trajectory(name)
    h = 1e-5
    for t in (0.0, 0.37, 2.2):
        r, rp, rm = tr(t), tr(t + h), tr(t - h)
        for i in range(3):
            assert r[i + 1] == pytest.approx((rp[i] - rm[i]) / (2 * h), rel=1e-6, abs=1e-9)
    assert make_trajectory('vfs')(0.0).z_d == pytest.approx(0.01)
    assert make_trajectory('ramp')(2.0).z_d == pytest.approx(0.02)
