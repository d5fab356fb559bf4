import math

import pytest
from eha_plant.disturbance import LumpedDisturbance
from eha_plant.fault import LeakageFault
from eha_plant.parameters import PlantParameters
from eha_plant.plant import EHAPlant

from eha_plant import dynamics

P = PlantParameters()


def test_parameters_validate_names_field():
    P.validate()
    with pytest.raises(ValueError, match='Vc'):
        PlantParameters(Vc=0.0).validate()
    with pytest.raises(ValueError, match='beta_e'):
        PlantParameters(beta_e=float('nan')).validate()


def test_rest_stays_at_rest():
    plant = EHAPlant(P, LumpedDisturbance(enabled=False), None, x0=(0.01, 0.0, 0.0))
    for _ in range(200):
        plant.step(0.0, 1e-3)
    assert plant.state == (0.01, 0.0, 0.0)
    assert plant.t == pytest.approx(0.2, abs=1e-12)
    assert plant.truth() == (0.0, 0.0, 0.0, 0.0)


def test_valve_flow_hand_values():
    # Q_L = ks u sqrt(Ps - sign(u) P_L)
    assert dynamics.valve_flow(2.0, 4e6, P) == pytest.approx(3.2e-8 * 2.0 * math.sqrt(12e6))
    assert dynamics.valve_flow(-1.0, 4e6, P) == pytest.approx(-3.2e-8 * math.sqrt(20e6))
    assert dynamics.valve_flow(1.0, 20e6, P) == 0.0  # sqrt argument clamped at 0
    assert dynamics.valve_flow(0.0, 1e6, P) == 0.0
    g = dynamics.g3(0.0, 1.0, P)
    assert g == pytest.approx(4 * 4e-4 * 1.25e9 * 3.2e-8 / 6e-5 * 4000.0)  # ~4.27e6
    assert dynamics.f3(0.1, 10.0, P) == pytest.approx(
        -(4 * 1.25e9 * 5e-13 / 6e-5) * 10.0 - (4 * 1.25e9 * 16e-8 / 6e-5) * 0.1)
    assert dynamics.f2(0.2, P) == -90.0


def test_fault_profile_eq6():
    f = LeakageFault(3.5e-11, 10.0)
    assert not f.active and f.cf(20.0) == 0.0
    f.start(10.0)
    assert f.active
    assert f.cf(9.999) == 0.0
    assert f.cf(10.0) == 0.0
    assert f.cf(10.1) == pytest.approx((1 - math.exp(-1.0)) * 3.5e-11)
    assert f.cf(100.0) == pytest.approx(3.5e-11)
    f.clear()
    assert not f.active and f.cf(20.0) == 0.0
    with pytest.raises(ValueError):
        LeakageFault(-1.0, 10.0)
    with pytest.raises(ValueError):
        LeakageFault(1e-11, 0.0)
    with pytest.raises(ValueError):
        LeakageFault(1e-11, 1.0, t0=float('nan'))


def test_leakage_and_sigma2_truth():
    # upsilon = Cf sqrt(|P_L|) sign(P_L); sigma2 = 4 A beta_e / Vc (q_Le - upsilon)
    assert dynamics.leakage_flow(1e-10, -4e6) == pytest.approx(-1e-10 * 2000.0)
    fault = LeakageFault(1e-10, 10.0, t0=0.0)
    plant = EHAPlant(P, LumpedDisturbance(enabled=False), fault, x0=(0.0, 0.0, 400.0), t0=1.0)
    tr = plant.truth()
    cf = (1 - math.exp(-10.0)) * 1e-10
    assert tr.cf == pytest.approx(cf)
    assert tr.p_l == pytest.approx(1e6)
    assert tr.sigma2 == pytest.approx(-(4 * 4e-4 * 1.25e9 / 6e-5) * cf * 1000.0)


def test_rejects_non_finite_input_and_keeps_state():
    plant = EHAPlant(P, LumpedDisturbance(), None, x0=(0.01, 0.0, 0.0))
    plant.step(0.01, 1e-3)
    before = (plant.t, plant.state)
    for bad in (float('nan'), float('inf'), -float('inf')):
        with pytest.raises(ValueError):
            plant.step(bad, 1e-3)
    assert (plant.t, plant.state) == before


def test_rk4_matches_linearised_free_response():
    # Small free oscillation of the hydraulic mode: energy must decay (kb damping), and
    # halving the RK4 step must not change the state noticeably (converged integration).
    a = EHAPlant(P, None, None, x0=(0.0, 0.01, 0.0), substeps=50)
    b = EHAPlant(P, None, None, x0=(0.0, 0.01, 0.0), substeps=100)
    for _ in range(20):
        a.step(0.0, 1e-3)
        b.step(0.0, 1e-3)
    for x, y in zip(a.state, b.state, strict=True):
        assert x == pytest.approx(y, rel=1e-5, abs=1e-12)
    z, v, F = a.state
    energy0 = 0.5 * P.m * 0.01 ** 2
    energy = 0.5 * P.m * v ** 2 + 0.5 * F ** 2 / P.hydraulic_stiffness
    assert energy < energy0
