"""ac_law: the printed update laws (32), (34) unchanged, and the 'tracking' law
wa' = (34) + (beta_e3/2) h e3 against a step computed by hand (docs/paper-mapping.md section 10).
"""

import math

import numpy as np
import pytest
from eha_controller.actor_critic import AC_LAW_CODES, ActorCriticInner, _network
from eha_controller.gain_params import gain_specs
from eha_controller.gains import AC_LAWS, ControllerGains
from eha_plant.parameters import PlantParameters

TS = 1e-3
BA, BC = 5.5, 23.0


def _hand_step(wa, wc, centres, x, bb, beta_e3=None, e3=0.0):
    """One Euler step of (32) and (34) [+ (beta_e3/2) h e3], written out with numpy."""
    h = np.exp(-((x[0] - centres) ** 2 + (x[1] - centres) ** 2 + (x[2] - centres) ** 2) / bb)
    wc_dot = -BC * h * (h @ wc)
    wa_dot = -h * (h @ (BA * (wa - wc) + BC * wc))
    if beta_e3 is not None:
        wa_dot = wa_dot + 0.5 * beta_e3 * h * e3
    return 0.5 * (wa @ h), wa + TS * wa_dot, wc + TS * wc_dot


def _sample(seed):
    rng = np.random.default_rng(seed)
    centres = np.linspace(-2.5, 2.5, 5)
    return rng.uniform(-5, 5, 5), rng.uniform(-1, 1, 5), centres, rng.normal(0, 1, 3)


def test_default_is_printed():
    g = ControllerGains()
    assert g.ac_law == 'printed' and AC_LAWS == ('printed', 'tracking')
    assert AC_LAW_CODES == {'printed': 0, 'tracking': 1}


@pytest.mark.parametrize('seed', range(5))
def test_printed_law_unchanged(seed):
    wa, wc, centres, x = _sample(seed)
    old = _network(wa, wc, centres, *x, 0.25, TS, BA, BC)        # the call of before
    new = _network(wa, wc, centres, *x, 0.25, TS, BA, BC, 0, 1e4, 123.0)
    assert old[0] == new[0]
    assert np.array_equal(old[1], new[1]) and np.array_equal(old[2], new[2])
    nn, wa1, wc1 = _hand_step(wa, wc, centres, x, 0.25)
    assert math.isclose(new[0], nn, rel_tol=1e-12)
    np.testing.assert_allclose(new[1], wa1, rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(new[2], wc1, rtol=1e-12, atol=1e-15)


@pytest.mark.parametrize('seed', range(5))
def test_tracking_law_against_hand_step(seed):
    wa, wc, centres, x = _sample(seed)
    beta_e3, e3 = 250.0, -37.0
    nn, wa1, wc1 = _network(wa, wc, centres, *x, 0.25, TS, BA, BC, 1, beta_e3, e3)
    hn, hwa, hwc = _hand_step(wa, wc, centres, x, 0.25, beta_e3, e3)
    assert math.isclose(nn, hn, rel_tol=1e-12)
    np.testing.assert_allclose(wa1, hwa, rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(wc1, hwc, rtol=1e-12, atol=1e-15)
    # the critic is the printed one; the actor moves along h, with the sign of e3
    printed = _network(wa, wc, centres, *x, 0.25, TS, BA, BC)
    assert np.array_equal(wc1, printed[2])
    dh = wa1 - printed[1]
    h = np.exp(-((x[:, None] - centres) ** 2).sum(axis=0) / 0.25)
    np.testing.assert_allclose(dh, TS * 0.5 * beta_e3 * e3 * h, rtol=1e-9, atol=1e-15)


def test_tracking_kernel_jitted_equals_python():
    if not hasattr(_network, 'py_func'):
        pytest.skip('numba jit is off')
    for seed in range(20):
        wa, wc, centres, x = _sample(seed)
        args = (wa, wc, centres, *x, 0.25, TS, BA, BC, 1, 1e3, 12.5)
        a, b = _network(*args), _network.py_func(*args)
        assert a[0] == b[0]
        assert np.array_equal(a[1], b[1]) and np.array_equal(a[2], b[2])


def test_inner_loop_step_uses_the_law():
    p = PlantParameters()
    g = ControllerGains(n_nodes=5, e3_scale=100.0)
    z, v, F, alpha2 = 0.004, 0.01, 150.0, 120.0
    out = {}
    for law in AC_LAWS:
        inner = ActorCriticInner(g.replace(ac_law=law, beta_e3=400.0), p, TS)
        wa0, wc0 = inner.wa.copy(), inner.wc.copy()
        r = inner.step(0.0, z, v, F, (alpha2, 0.0), 0.0)
        x = np.array([z / g.z_scale, v / g.v_scale, (F - alpha2) / g.e3_scale])
        _, hwa, hwc = _hand_step(wa0, wc0, inner.centres, x, g.width ** 2,
                                 400.0 if law == 'tracking' else None, F - alpha2)
        np.testing.assert_allclose(inner.wa, hwa, rtol=1e-12)
        np.testing.assert_allclose(inner.wc, hwc, rtol=1e-12)
        out[law] = r.u
    assert out['printed'] == out['tracking']   # the weights of step k act from step k + 1


def test_validation_and_parameter_row():
    g = ControllerGains().with_overrides(['ac_law=tracking', 'beta_e3=100'])
    assert g.ac_law == 'tracking' and g.beta_e3 == 100.0
    with pytest.raises(ValueError, match='ac_law'):
        ControllerGains(ac_law='hjb').validate()
    with pytest.raises(ValueError, match='beta_e3'):
        ControllerGains(beta_e3=-1.0).validate()
    rows = {s.name: s for s in gain_specs('force_loop')}
    row = rows['gains.ac_law']
    assert row.default == 'printed' and row.choices == AC_LAWS
    assert row.check('tracking') is None and row.check('nope') is not None
    assert rows['gains.beta_e3'].check(-1.0) is not None
