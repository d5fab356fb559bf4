"""Reference trajectories (eha_controller.trajectory): the analytic derivatives against finite
differences, the held-out ones' ranges, and the registry's held-out list against tuning."""

import math

import numpy as np
import pytest

from eha_common import registry
from eha_controller import trajectory as tr

H = 1e-6        # [s] central-difference step (at a move's end the jerk has a kink: the
#                 difference of the acceleration is off by snap H / 4 there)


def _series(name, t):
    traj = tr.make_trajectory(name)
    return np.array([tuple(traj(float(x))) for x in t])


@pytest.mark.parametrize('name', registry.TRAJECTORIES)
def test_derivatives_match_finite_differences(name):
    """z_d', z_d'', z_d''' equal the central differences of the order below (each within
    1e-5 of its own scale), at times that include the S-curve's move ends and dwells."""
    traj = tr.make_trajectory(name)
    rng = np.random.default_rng(3)
    times = np.concatenate([rng.uniform(0.0, 30.0, 400), np.arange(0.0, 30.0, 0.37)])
    scale = np.max(np.abs(_series(name, np.arange(0.0, 30.0, 1e-3))), axis=0)
    for t in times:
        lo, hi = traj(t - H), traj(t + H)
        here = traj(t)
        for order in range(3):
            fd = (hi[order] - lo[order]) / (2.0 * H)
            assert abs(fd - here[order + 1]) <= 1e-5 * max(scale[order + 1], 1e-9) + 1e-9, \
                (name, t, order, fd, here[order + 1])


def test_registry_and_trajectory_modules_agree():
    assert tuple(tr.TRAJECTORIES) == registry.TRAJECTORIES
    assert set(registry.HELD_OUT_TRAJECTORIES) <= set(registry.TRAJECTORIES)
    assert set(registry.TRAJECTORY_LABELS) == set(registry.TRAJECTORIES)
    assert len(registry.HELD_OUT_TRAJECTORIES) >= 2
    assert registry.PAPER_TRAJECTORIES == ('vfs', 'ramp')


def test_tuning_never_sees_a_held_out_trajectory():
    from eha_bringup.commands import tune
    trained = {traj for traj, _ in tune.TRAIN_RUNS}
    assert trained == {'vfs', 'ramp'}
    assert not trained & set(registry.HELD_OUT_TRAJECTORIES)


def test_evaluation_seeds_are_not_training_seeds():
    from eha_bringup.commands import sweep, tune
    seeds = {sweep.run_seed(0, i) for i in range(2100)}
    assert len(seeds) == 2100
    assert not seeds & {*tune.TRAIN_SEEDS, *tune.BENCH_TRAIN_SEEDS}
    assert not seeds & tune.RESERVED_SEEDS   # every seed --draws can train on
    assert set(tune.train_seeds('ideal', 12)) <= tune.RESERVED_SEEDS
    assert sweep.run_seed(0, 5) == 5 and sweep.run_seed(7, 3) == 7 * 100003 + 3


def test_multisine_content_and_start():
    ms = tr.Multisine()
    f = np.array(ms.omegas) / (2.0 * math.pi)
    assert f.min() == 0.5 and f.max() == 5.0
    r0 = ms(0.0)
    assert r0.z_d == 0.005 and r0.z_d_dot == 0.0
    # every component has the same velocity amplitude (15 mm/s)
    assert np.allclose(np.array(ms.amplitudes) * np.array(ms.omegas), 0.015)
    # its spectrum: the four lines and nothing else above 1 % of the largest
    t = np.arange(0.0, 20.0, 1e-3)
    z = _series('multisine', t)[:, 0]
    spec = np.abs(np.fft.rfft(z - z.mean()))
    freqs = np.fft.rfftfreq(len(z), 1e-3)
    lines = freqs[spec > 0.01 * spec.max()]
    assert set(np.round(lines, 2)) == {0.5, 1.1, 2.3, 5.0}


def test_scurve_moves_are_smooth_and_reach_their_targets():
    sc = tr.SCurve()
    assert sc.cycle == pytest.approx(7.8)
    t = np.arange(0.0, 30.0, 1e-3)
    r = _series('scurve', t)
    # continuous position, velocity, acceleration and jerk: no step larger than the
    # slope allows over one sample
    for order in range(3):
        step = np.max(np.abs(np.diff(r[:, order])))
        assert step <= np.max(np.abs(r[:, order + 1])) * 1e-3 * 1.01
    jerk_steps = np.max(np.abs(np.diff(r[:, 3])))
    assert jerk_steps < 0.05 * np.max(np.abs(r[:, 3]))
    # at rest at each target during its dwell
    for t_begin, z_from, dist, move in sc.segments:
        end = sc(t_begin + move + 1e-6)
        assert end.z_d == pytest.approx(z_from + dist, abs=1e-12)
        assert end.z_d_dot == end.z_d_ddot == end.z_d_dddot == 0.0
    # the cycle repeats
    assert tuple(sc(2.3)) == pytest.approx(tuple(sc(2.3 + sc.cycle)), abs=1e-12)
    with pytest.raises(ValueError, match='return to its start'):
        tr.SCurve(moves=((0.02, 1.0, 1.0),))


def test_smoothstep7():
    assert tr.smoothstep7(0.0) == (0.0, 0.0, 0.0, 0.0)
    assert tr.smoothstep7(1.0) == (1.0, 0.0, 0.0, 0.0)
    p, p1, p2, p3 = tr.smoothstep7(0.5)
    assert p == pytest.approx(0.5) and p1 == pytest.approx(35.0 / 16.0) and p2 == \
        pytest.approx(0.0, abs=1e-12) and p3 < 0.0


@pytest.mark.parametrize('name', registry.HELD_OUT_TRAJECTORIES)
def test_held_out_trajectories_stay_in_the_range_the_paper_covers(name):
    """Inside the positions vfs and ramp already visit (-10 to 300 mm), and at most 60 mm/s:
    under 2 % of the valve's no-load flow at 10 V (ks u_max sqrt(Ps) / A = 3.2 m/s)."""
    r = _series(name, np.arange(0.0, 30.0, 1e-3))
    assert 0.0 <= r[:, 0].min() and r[:, 0].max() <= 0.031
    assert np.max(np.abs(r[:, 1])) <= 0.06
    assert np.max(np.abs(r[:, 2])) <= 1.0 and np.max(np.abs(r[:, 3])) <= 20.0


def test_motionless_error():
    t = np.arange(0.0, 30.0, 1e-3)
    e = np.asarray(tr.motionless_error('ramp', t))
    assert e[0] == 0.0 and e[-1] == pytest.approx(-0.01 * t[-1])
    assert np.sqrt(np.mean(e ** 2)) * 1e3 == pytest.approx(173.2, abs=0.05)
    e = np.asarray(tr.motionless_error('vfs', t))
    assert np.sqrt(np.mean(e ** 2)) * 1e3 == pytest.approx(10.0, abs=0.01)


@pytest.mark.parametrize('name', registry.HELD_OUT_TRAJECTORIES)
def test_held_out_runs_equal_on_both_engines(name):
    """The jitted loop follows a held-out reference bit for bit as the Python engine does."""
    from eha_bringup.engine import run_in_process
    from eha_bringup.scenarios import get_scenario

    from eha_bringup import gainsets, jit_engine, system
    sections = (system.profile_sections('realistic', 4),)
    g = gainsets.load('tuned', 'proposed')
    sc = get_scenario(name, 'case1')
    a = run_in_process('proposed', sc, g, 1.0, sections=sections)
    b = jit_engine.run('proposed', sc, g, 1.0, sections=sections, fallback=False)
    for key in ('z_d', 'z_true', 'u'):
        assert np.array_equal(a.data[key], b.data[key]), key
    assert np.ptp(a.data['z_d']) > 1e-3
