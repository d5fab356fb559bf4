import math

import pytest
from eha_observers.matched import MatchedObserver
from eha_observers.mismatched import MismatchedObserver
from eha_plant.parameters import PlantParameters

from eha_plant import dynamics

P = PlantParameters()
TS = 1e-3


def _run(obs, samples, n):
    return [obs.update(*samples) for _ in range(n)]


def test_mismatched_converges_at_bandwidth():
    # A constant sigma1 = d balanced by F = -d: the piston stays at rest (v = 0), and the
    # estimate must approach d as 1 - exp(-kappa1 t).
    kappa1, d = 60.0, 7.0
    obs = MismatchedObserver(kappa1, P, TS)
    est = _run(obs, (0.0, -d, 0.0), 1001)
    assert est[0] == 0.0  # first update: estimate 0
    k_tau = round(1.0 / kappa1 / TS)
    err0 = d - est[0]
    ratio = (d - est[k_tau]) / err0
    assert ratio == pytest.approx(math.exp(-kappa1 * k_tau * TS), rel=1e-9)
    assert ratio == pytest.approx(math.exp(-1.0), rel=0.05)
    assert abs(d - est[-1]) < 1e-9 * d + 1e-12


def test_matched_converges_at_bandwidth():
    # F held at 0 with u = u0: sigma2 = -g3 u0 keeps F constant.
    kappa2, u0 = 5.5, 0.01
    sigma2 = -dynamics.g3(0.0, u0, P) * u0
    obs = MatchedObserver(kappa2, P, TS)
    est = [obs.update(0.0, 0.0, 0.0 if k == 0 else u0) for k in range(3001)]
    assert est[0] == 0.0
    k_tau = round(1.0 / kappa2 / TS)
    # u_{k-1} = u0 from k = 1 on, so the response starts one step late
    ratio = (sigma2 - est[k_tau + 1]) / sigma2
    assert ratio == pytest.approx(math.exp(-1.0), rel=0.05)
    assert abs(sigma2 - est[-1]) < 1e-6 * abs(sigma2)


def test_mismatched_tracks_sliding_term():
    # eq. (14): sigma1_tilde' = sigma1' - kappa1 sigma1_tilde - s: with d = 0 and a constant
    # s the estimate settles at s / kappa1.
    obs = MismatchedObserver(60.0, P, TS)
    est = _run(obs, (0.0, 0.0, 3.0), 2000)
    assert est[-1] == pytest.approx(3.0 / 60.0, rel=1e-6)


def test_observers_reject_non_finite_and_reset():
    obs = MismatchedObserver(60.0, P, TS)
    obs.update(0.0, 1.0, 0.0)
    chi = obs.chi
    with pytest.raises(ValueError):
        obs.update(float('nan'), 1.0, 0.0)
    assert obs.chi == chi
    obs.reset()
    assert obs.update(0.3, 5.0, 0.0) == 0.0
    with pytest.raises(ValueError):
        MatchedObserver(-1.0, P, TS)
    m = MatchedObserver(5.5, P, TS)
    with pytest.raises(ValueError):
        m.update(0.0, 0.0, float('inf'))
