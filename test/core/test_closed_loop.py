import numpy as np
import pytest
from eha_analysis.metrics import rms, tracking_metrics
from eha_bringup.engine import run_in_process
from eha_bringup.scenarios import get_scenario

# Bounds (mm) on the vfs reference (10 mm amplitude) over 3 s, case 1. The proposed NTSMC
# with k1 = 50 N of switching gain dominates every residual (|sigma1_tilde + e3| < k1), so it
# holds s ~ 0 and tracks to micrometres. The baselines' position stiffness is soft in SI
# (DBC: k1 k2 = 1000 N/m, BSMCDO: eta k2 = 200 N/m), so force-loop residuals of a few N
# give errors of several mm; bounded well below the 10 mm amplitude x 2.5 is the check.
BOUNDS = {'proposed': 0.05, 'bsmcdo': 15.0, 'dbc': 25.0}


@pytest.fixture(scope='module')
def vfs5():
    sc = get_scenario('vfs', 'case1')
    return {c: run_in_process(c, sc, duration=5.0) for c in ('dbc', 'bsmcdo', 'proposed')}


@pytest.mark.parametrize('controller', ['proposed', 'bsmcdo', 'dbc'])
def test_each_controller_tracks_vfs(vfs5, controller):
    r = vfs5[controller]
    m = tracking_metrics(r.t[:3000], r.e[:3000])
    assert m['full']['erms'] < BOUNDS[controller]
    assert np.all(np.isfinite(r.u)) and np.max(np.abs(r.u)) <= 10.0


def test_ordering_vfs_case1(vfs5):
    e = {c: r.metrics()['full']['erms'] for c, r in vfs5.items()}
    assert e['proposed'] < e['bsmcdo'] < e['dbc']


def test_mismatched_observer_in_loop(vfs5):
    r = vfs5['proposed']
    k = r.t >= 1.0
    assert rms((r.sigma1_hat - r.sigma1)[k]) < 0.2 * rms(r.sigma1[k])


def test_data_flow_initial_samples(vfs5):
    r = vfs5['proposed']
    assert r.t[0] == 0.0 and r.t[1] == pytest.approx(1e-3)
    assert r.sigma1_hat[0] == 0.0 and r.sigma2_hat[0] == 0.0
    assert r.e3[0] == r.F[0] - 0.0  # alpha2_{-1} = 0
    assert r.e3[5] == pytest.approx(r.F[5] - r.alpha2[4])  # inner uses outer of step k-1
    assert len(r.t) == 5000


def test_metrics_windows():
    t = np.arange(0, 30, 1e-3)
    e = np.where(t < 10, 1e-3, -2e-3)
    m = tracking_metrics(t, e, t_fault=10.0)
    assert m['pre_fault'] == pytest.approx({'erms': 1.0, 'ea': 1.0, 'emax': 1.0})
    assert m['post_fault']['erms'] == pytest.approx(2.0)
    assert m['full']['ea'] == pytest.approx((10 * 1 + 20 * 2) / 30, rel=1e-3)
    assert m['full']['erms'] == pytest.approx(np.sqrt((10 + 20 * 4) / 30), rel=1e-3)
    assert set(tracking_metrics(t, e)) == {'full', 'from_1s'}


def test_scenarios():
    s = get_scenario('ramp', 'case2')
    assert (s.duration, s.Ts, s.substeps, s.fault.t0, s.fault.cf0) == (30.0, 1e-3, 50, 10.0,
                                                                        3.5e-11)
    assert get_scenario('vfs', 'case1').fault is None
    assert get_scenario('vfs', 'case2-severe').fault.cf0 == 3.5e-8
    with pytest.raises(ValueError):
        get_scenario('vfs', 'case3')
    with pytest.raises(ValueError):
        get_scenario('sine', 'case1')
    with pytest.raises(ValueError):
        run_in_process('proposed', s, duration=-1.0)
