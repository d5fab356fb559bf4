import math

import numpy as np
import pytest
from eha_controller.gains import ControllerGains
from eha_controller.ntsmc import OuterOutput
from eha_controller.registry import make_controller
from eha_plant.parameters import PlantParameters

P = PlantParameters()
TS = 1e-3


def test_one_step_updates_match_printed_laws():
    g = ControllerGains(n_nodes=5, alpha2_feedforward=True)
    _, inner = make_controller('proposed', g, P, TS)
    rng = np.random.default_rng(1)
    inner.wa = rng.uniform(0, 5, 5)
    inner.wc = rng.uniform(0, 1, 5)
    wa0, wc0 = inner.wa.copy(), inner.wc.copy()
    z, v, F, s2 = 0.012, 0.03, 20.0, 150.0
    outer = OuterOutput(alpha2=15.0, alpha2_dot=40.0, s=0.1, e1=1e-5)
    out = inner.step(0.0, z, v, F, outer, s2)
    # by hand
    e3 = F - 15.0
    x = (z / g.z_scale, v / g.v_scale, e3 / g.e3_scale)
    centres = [-2.5 + 1.25 * i for i in range(5)]
    h = np.array([math.exp(-sum((xi - c) ** 2 for xi in x) / 0.25) for c in centres])
    hwc = sum(h[i] * wc0[i] for i in range(5))
    wc1 = wc0 - TS * g.beta_c * h * hwc                            # eq. (32)
    mix = sum(h[i] * (g.beta_a * (wa0[i] - wc0[i]) + g.beta_c * wc0[i]) for i in range(5))
    wa1 = wa0 - TS * h * mix                                       # eq. (34)
    f3 = -(4 * P.beta_e * P.C0 / P.Vc) * F - (4 * P.beta_e * P.A ** 2 / P.Vc) * v
    w = -g.k3 * e3 - f3 - s2 - 0.5 * float(wa0 @ h) + 40.0        # eq. (33), 1/g3 fix
    g3 = 4 * P.A * P.beta_e * P.ks / P.Vc * math.sqrt(P.Ps - math.copysign(1, w) * F / P.A)
    assert out.e3 == pytest.approx(e3)
    assert out.u == pytest.approx(w / g3, rel=1e-12)
    assert inner.wc == pytest.approx(wc1, rel=1e-12)
    assert inner.wa == pytest.approx(wa1, rel=1e-12)
    assert out.wa_norm == pytest.approx(np.linalg.norm(wa0))
    assert out.wc_norm == pytest.approx(np.linalg.norm(wc0))


def test_flags_and_saturation():
    g = ControllerGains(use_actor_critic=False, alpha2_feedforward=False)
    _, inner = make_controller('proposed', g, P, TS)
    out = inner.step(0.0, 0.0, 0.0, 0.0, OuterOutput(1e8, 0.0, 0.0, 0.0), 0.0)
    assert out.u == g.u_max
    assert inner.wa == pytest.approx(np.full(25, 4.0))  # no learning without the NN term


def test_non_finite_inputs_raise_and_leave_state():
    outer, inner = make_controller('proposed', None, P, TS)
    wa = inner.wa.copy()
    with pytest.raises(ValueError):
        inner.step(0.0, 0.0, float('nan'), 0.0, OuterOutput(0, 0, 0, 0), 0.0)
    with pytest.raises(ValueError):
        inner.step(0.0, 0.0, 0.0, 0.0, OuterOutput(float('inf'), 0, 0, 0), 0.0)
    assert np.array_equal(inner.wa, wa)
    with pytest.raises(ValueError):
        outer.step(0.0, 0.0, 0.0, 0.0, (0.0, 0.0, 0.0, 0.0), float('nan'))
    for name in ('dbc', 'bsmcdo'):
        o, i = make_controller(name, None, P, TS)
        with pytest.raises(ValueError):
            o.step(0.0, float('inf'), 0.0, 0.0, (0.0, 0.0, 0.0, 0.0), 0.0)
        with pytest.raises(ValueError):
            i.step(0.0, 0.0, 0.0, float('nan'), OuterOutput(0, 0, 0, 0), 0.0)


def test_gains_validation_and_overrides():
    with pytest.raises(ValueError, match='theta'):
        ControllerGains(theta=1.5).validate()
    with pytest.raises(ValueError, match='k3'):
        ControllerGains(k3=float('nan')).validate()
    g = ControllerGains().with_overrides(['k3=30', 'use_actor_critic=false', 'n_nodes=7'])
    assert (g.k3, g.use_actor_critic, g.n_nodes) == (30.0, False, 7)
    with pytest.raises(ValueError):
        ControllerGains().with_overrides(['nope=1'])
    with pytest.raises(ValueError):
        make_controller('pid', None, P, TS)


def test_network_kernel_jitted_equals_python():
    # EHA_NO_JIT=1 runs the same kernel as Python: the arithmetic must not depend on it
    from eha_controller.actor_critic import _network
    if not hasattr(_network, 'py_func'):
        pytest.skip('numba jit is off')
    rng = np.random.default_rng(7)
    centres = np.linspace(-2.5, 2.5, 25)
    for _ in range(200):
        wa, wc = rng.uniform(-5, 5, 25), rng.uniform(-1, 1, 25)
        x = rng.normal(0, 2, 3)
        args = (wa, wc, centres, *x, 0.25, 1e-3, 5.5, 23.0)
        a, b = _network(*args), _network.py_func(*args)
        assert a[0] == b[0]
        assert np.array_equal(a[1], b[1]) and np.array_equal(a[2], b[2])
