"""Hand-computed checks of the practitioner's baselines (docs/paper-mapping.md section 11):
the pidff position loop (PID + velocity/acceleration feedforward, conditional integration at
the force limit), the PI force loop with flow compensation and anti-windup at u_max (pidff
and adrc), the third-order LESO step and the ADRC position loop (Gao 2003). Every expected
value is plain arithmetic on literal gains and Table 1 parameters."""


import pytest
from eha_controller.adrc import ADRCOuter, leso_step
from eha_controller.gains import ControllerGains
from eha_controller.pidff import PIDFFInner, PIDFFOuter
from eha_plant.parameters import PlantParameters
from test_laws import KB, PS, A, M, f3, g3  # the hand-written eq. 7

from eha_common import registry

P = PlantParameters()
TS = 1e-3
KP, KI, KD, KF, KFI, WO, WC, UMAX = 2e5, 3e6, 1500.0, 300.0, 2000.0, 400.0, 60.0, 10.0
G = ControllerGains(pid_kp=KP, pid_ki=KI, pid_kd=KD, kf=KF, kf_i=KFI, adrc_wo=WO,
                    adrc_wc=WC, u_max=UMAX)
#: (z, v, F, z_d, z_d', z_d'', z_d''')
STATE = (0.0123, 0.031, 35.0, 0.012, 0.03, 0.2, -1.5)


def _approx(x):
    return pytest.approx(x, rel=1e-12, abs=1e-15)


def test_the_registry_has_them_as_builtins_without_observers():
    names = [c.name for c in registry.BUILTIN_CONTROLLERS]
    assert names == ['dbc', 'bsmcdo', 'proposed', 'pidff', 'adrc']
    assert not registry.controller('pidff').uses_observers
    assert not registry.controller('adrc').uses_observers


def test_pidff_outer_by_hand_two_steps():
    z, v, F, zd, zd1, zd2, zd3 = STATE
    law = PIDFFOuter(G, P, TS)
    xi = 0.0
    for _ in range(2):                                     # the integrator carries over
        e1, e1d = z - zd, v - zd1
        alpha2 = M * zd2 + KB * zd1 - KP * e1 - KI * xi - KD * e1d
        e1dd = (-KB * v + F) / M - zd2
        alpha2_dot = M * zd3 + KB * zd2 - KP * e1d - KI * e1 - KD * e1dd
        assert abs(alpha2) < A * PS
        out = law.step(0.0, z, v, F, (zd, zd1, zd2, zd3), 123.0)   # sigma1_hat unused
        assert out.alpha2 == _approx(alpha2)
        assert out.alpha2_dot == _approx(alpha2_dot)
        assert out.s == _approx(e1d) and out.e1 == _approx(e1)
        xi += TS * e1
        assert law.xi == _approx(xi)
    law.reset()
    assert law.xi == 0.0


def test_pidff_outer_clamps_at_the_force_limit_and_freezes_its_integrator():
    z, v, F, zd, zd1, zd2, zd3 = STATE
    law = PIDFFOuter(G, P, TS)
    z = zd - 0.05                          # 50 mm behind: alpha2* = kp 0.05 + ... > A Ps
    e1 = z - zd
    assert M * zd2 + KB * zd1 - KP * e1 - KD * (v - zd1) > A * PS
    out = law.step(0.0, z, v, F, (zd, zd1, zd2, zd3), 0.0)
    assert out.alpha2 == A * PS and out.alpha2_dot == 0.0
    assert law.xi == 0.0                   # e1 < 0 would raise alpha2* further: frozen
    # clamped by a wound-up integral while e1 > 0 pulls alpha2* back: it integrates
    law.xi, z = -5e-3, zd + 1e-3
    assert M * zd2 + KB * zd1 - KP * 1e-3 - KI * -5e-3 - KD * (v - zd1) > A * PS
    out = law.step(0.0, z, v, F, (zd, zd1, zd2, zd3), 0.0)
    assert out.alpha2 == A * PS and law.xi == _approx(-5e-3 + TS * (z - zd))


def test_pi_force_loop_by_hand_and_its_anti_windup():
    z, v, F = 0.0123, 0.031, 35.0
    alpha2, alpha2_dot = 60.0, -800.0
    law = PIDFFInner(G, P, TS)
    law.xi3 = -0.02
    e3 = F - alpha2
    w = alpha2_dot - f3(v, F) - KF * e3 - KFI * (-0.02)
    u = w / g3(F, w)
    assert abs(u) < UMAX
    out = law.step(0.0, z, v, F, (alpha2, alpha2_dot, 0.0, 0.0), 99.0)  # sigma2_hat unused
    assert out.u == _approx(u) and out.e3 == _approx(e3)
    assert law.xi3 == _approx(-0.02 + TS * e3)
    # saturated: a force error that pushes u further out does not integrate ...
    alpha2, alpha2_dot = 2000.0, 6e7
    e3 = F - alpha2
    w = alpha2_dot - f3(v, F) - KF * e3 - KFI * law.xi3
    assert w / g3(F, w) > UMAX and e3 * w < 0
    before = law.xi3
    out = law.step(0.0, z, v, F, (alpha2, alpha2_dot, 0.0, 0.0), 0.0)
    assert out.u == UMAX and law.xi3 == before
    # ... one that pulls it back does
    law.xi3 = -3e4                         # the integral term alone saturates u
    alpha2, alpha2_dot = F - 1.0, 0.0      # e3 = +1 N, w > 0
    w = alpha2_dot - f3(v, F) - KF * 1.0 - KFI * (-3e4)
    assert w / g3(F, w) > UMAX
    out = law.step(0.0, z, v, F, (alpha2, alpha2_dot, 0.0, 0.0), 0.0)
    assert out.u == UMAX and law.xi3 == _approx(-3e4 + TS * 1.0)


def test_partial_flow_compensation_by_hand():
    """kf_flow = c scales the flow compensation: w = alpha2_dot - c f3 - kf e3 - kf_i xi3;
    the default c = 1 is the full compensation (pidff's shipped laws unchanged)."""
    z, v, F = 0.0123, 0.031, 35.0
    alpha2, alpha2_dot = 60.0, -800.0
    assert ControllerGains().kf_flow == 1.0
    e3 = F - alpha2
    for c in (1.0, 0.85, 0.0):
        law = PIDFFInner(G.replace(kf_flow=c), P, TS)
        law.xi3 = -0.02
        w = alpha2_dot - c * f3(v, F) - KF * e3 - KFI * (-0.02)
        out = law.step(0.0, z, v, F, (alpha2, alpha2_dot, 0.0, 0.0), 0.0)
        assert out.u == _approx(w / g3(F, w))
    with pytest.raises(ValueError, match='kf_flow'):
        G.replace(kf_flow=-0.1)


def test_leso_one_step_by_hand():
    x1, x2, x3, z, u = 0.010, 0.02, -3.0, 0.0102, 150.0
    b0 = 1 / M
    eps = z - x1                                           # 2e-4 m
    l1, l2, l3 = 3 * WO, 3 * WO ** 2, WO ** 3              # Gao 2003
    expected = (x1 + TS * (x2 + l1 * eps),
                x2 + TS * (x3 + b0 * u + l2 * eps),
                x3 + TS * (l3 * eps))
    assert (l1, l2, l3) == (1200.0, 480000.0, 64000000.0)
    got = leso_step(WO, b0, TS, x1, x2, x3, z, u)
    for a, b in zip(got, expected, strict=True):
        assert a == _approx(b)
    # literal values: x1 = 0.01 + 1e-3 (0.02 + 0.24), x2 = 0.02 + 1e-3 (-3 + 33.3.. + 96),
    # x3 = -3 + 1e-3 * 12800
    assert got[0] == pytest.approx(0.01026, rel=1e-12)
    assert got[1] == pytest.approx(0.02 + 1e-3 * (-3 + 150 / 4.5 + 96), rel=1e-12)
    assert got[2] == pytest.approx(9.8, rel=1e-12)


def test_adrc_outer_by_hand_from_a_known_state():
    z, v, F, zd, zd1, zd2, zd3 = STATE
    law = ADRCOuter(G, P, TS)
    law.x, law.first = (0.0121, 0.025, -2.0), False
    x1, x2, x3 = law.x
    kp, kd, b0 = WC ** 2, 2 * WC, 1 / M
    u0 = kp * (zd - x1) + kd * (zd1 - x2) + zd2
    alpha2 = (u0 - x3) / b0
    eps = z - x1
    x1d = x2 + 3 * WO * eps
    x2d = x3 + b0 * alpha2 + 3 * WO ** 2 * eps
    x3d = WO ** 3 * eps
    alpha2_dot = (kp * (zd1 - x1d) + kd * (zd2 - x2d) + zd3 - x3d) / b0
    out = law.step(0.0, z, v, F, (zd, zd1, zd2, zd3), 7.0)      # v, F, sigma1_hat unused
    assert out.alpha2 == _approx(alpha2)
    assert out.alpha2_dot == _approx(alpha2_dot)
    assert out.s == _approx(x2 - zd1) and out.e1 == _approx(z - zd)
    for a, b in zip(law.x, (x1 + TS * x1d, x2 + TS * x2d, x3 + TS * x3d), strict=True):
        assert a == _approx(b)


def test_adrc_starts_its_observer_at_the_first_measurement():
    z, v, F, zd, zd1, zd2, zd3 = STATE
    law = ADRCOuter(G, P, TS)
    out = law.step(0.0, z, v, F, (zd, zd1, zd2, zd3), 0.0)
    u0 = WC ** 2 * (zd - z) + 2 * WC * zd1 + zd2               # x = (z, 0, 0)
    assert out.alpha2 == _approx(M * u0)
    assert law.x[0] == _approx(z) and law.x[2] == 0.0          # eps = 0 at the first step
    law.reset()
    assert law.first and law.x == (0.0, 0.0, 0.0)


@pytest.mark.parametrize('changes, match', [
    ({'adrc_wo': 1000.0}, 'adrc_wo must be < 1/Ts'),
    ({'adrc_wc': 0.0}, 'adrc_wc must be > 0'),
    ({'pid_ki': -1.0}, 'pid_ki must be >= 0'),
    ({'kf_i': float('nan')}, 'kf_i must be finite'),
    ({'kf': 0.0}, 'kf must be > 0'),
])
def test_bad_gains_are_refused(changes, match):
    with pytest.raises(ValueError, match=match):
        ADRCOuter(ControllerGains(**changes), P, TS)


def test_zero_integral_gains_are_pd_and_p():
    g = ControllerGains(pid_ki=0.0, kf_i=0.0)
    z, v, F, zd, zd1, zd2, zd3 = STATE
    out = PIDFFOuter(g, P, TS).step(0.0, z, v, F, (zd, zd1, zd2, zd3), 0.0)
    assert out.alpha2 == _approx(M * zd2 + KB * zd1 - g.pid_kp * (z - zd)
                                 - g.pid_kd * (v - zd1))
