"""Fair by default (issue 19): without --gains every command uses the set the shared procedure
tuned for its profile; ``--gains printed`` is the Section 4.1 set and says what it is."""

import json
import os
import subprocess
import sys

import numpy as np
import pytest
from eha_controller.gains import ControllerGains

from eha_bringup import gainsets, system
from eha_common import registry


def test_the_mapping_names_each_profile_and_falls_back_to_tuned(monkeypatch):
    assert set(system.PROFILES) <= set(system.DEFAULT_GAINS)
    assert system.DEFAULT_GAINS['ideal'] == system.DEFAULT_GAINS['realistic'] == 'tuned'
    assert system.DEFAULT_GAINS['bench'] == 'tuned_bench'
    assert gainsets.default_name('ideal') == 'tuned'
    expected = 'tuned_bench' if gainsets.path_of('tuned_bench').is_file() else 'tuned'
    assert gainsets.default_name('bench') == expected
    monkeypatch.setitem(system.DEFAULT_GAINS, 'ideal', 'not_shipped_anywhere')
    assert gainsets.default_name('ideal') == 'tuned'
    assert gainsets.resolve(None, 'realistic') == 'tuned'
    assert gainsets.resolve('printed', 'realistic') == 'printed'


@pytest.mark.parametrize('name', ['printed', 'default', None])
def test_printed_is_the_section_4_1_set(name):
    for c in ('dbc', 'bsmcdo', 'proposed'):
        assert gainsets.load(name, c) == ControllerGains()
    assert gainsets.is_printed(name) and not gainsets.is_printed('tuned')
    assert gainsets.describe(name) == 'printed (Section 4.1)'


def test_run_overrides_default_to_the_profiles_set():
    """eha run / compare without --gains: the nodes get the tuned set's gains sections."""
    from eha_bringup.commands.run import profile_overrides
    for profile in ('ideal', 'realistic'):
        got = profile_overrides(profile, 0, None, 'proposed')
        want = profile_overrides(profile, 0, 'tuned', 'proposed')
        assert got == want
        tuned = gainsets.load('tuned', 'proposed')
        assert got['force_loop']['gains.k3'] == tuned.k3 != ControllerGains().k3
    printed = profile_overrides('ideal', 0, 'printed', 'proposed')
    for node, section in system.gains_sections(ControllerGains()).items():
        assert {k: printed[node][k] for k in section} == section, node


def _sim(*args):
    return subprocess.run([sys.executable, '-m', 'eha_bringup.cli', 'sim', *args],
                          capture_output=True, text=True, env=os.environ.copy(), timeout=300)


def test_eha_sim_without_gains_is_the_tuned_set():
    args = ('--controller', 'bsmcdo', '--trajectory', 'ramp', '--duration', '0.5', '--json')
    plain, tuned, printed = (json.loads(_sim(*args, *extra).stdout) for extra in
                             ((), ('--gains', 'tuned'), ('--gains', 'printed')))
    assert plain['metrics'] == tuned['metrics'] != printed['metrics']
    assert plain['gains'] == 'tuned' and printed['gains'] == 'printed (Section 4.1)'
    assert plain['motionless']['erms'] > 0


def test_tables_say_which_set_and_the_printed_one_says_what_it_is():
    from eha_bringup.commands.sim import format_tables
    m = {'full': {'erms': 1.0, 'ea': 1.0, 'emax': 1.0}}
    results = {('dbc', 'vfs', 'case1'): m, ('dbc', 'multisine', 'case1'): m}
    still = {'vfs': {'erms': 10.0, 'ea': 8.0, 'emax': 20.0}, 'multisine':
             {'erms': 9.0, 'ea': 8.0, 'emax': 16.0}}
    text = format_tables(results, gains='printed', still=still)
    assert gainsets.PRINTED_NOTE in text and 'motionless piston' in gainsets.PRINTED_NOTE
    assert '| vfs | eRMS | 1.0000 | 10.0000 |' in text
    assert '| multisine (held out) | eRMS | 1.0000 | 9.0000 |' in text
    assert '| Trajectory | Metric | DBC | Motionless |' in text
    text = format_tables(results, gains='tuned', still=still)
    assert gainsets.PRINTED_NOTE not in text and 'Gains: tuned.' in text


@pytest.mark.parametrize('controller,case', [
    (c, k) for c in [e.name for e in registry.BUILTIN_CONTROLLERS] for k in ('case1', 'case2')])
def test_default_gains_track_within_a_tenth_of_a_motionless_piston(controller, case):
    """The done-when of issue 19 item 1 on 15 s runs (case2's fault at 10 s inside): every
    controller, vfs and ramp, case1 and case2, ideal and realistic, with no --gains."""
    from eha_analysis.metrics import tracking_metrics
    from eha_bringup.commands.sim import motionless
    from eha_bringup.jit_engine import run
    from eha_bringup.scenarios import get_scenario
    worst = 0.0
    for profile in ('ideal', 'realistic'):
        sections = (system.profile_sections(profile, 0),)
        g = gainsets.load(gainsets.resolve(None, profile), controller)
        for traj in ('vfs', 'ramp'):
            still = motionless(traj, 15.0)['erms']
            r = run(controller, get_scenario(traj, case), g, 15.0, sections=sections)
            e = tracking_metrics(r.data['t'], r.e)['full']['erms']
            assert np.isfinite(e) and e <= 0.1 * still, (profile, controller, traj, case, e)
            worst = max(worst, e / still)
    assert worst > 0.0


@pytest.mark.parametrize('controller', [e.name for e in registry.BUILTIN_CONTROLLERS])
def test_case2_raises_every_controllers_error_by_15_percent(controller):
    """Issue 19 item 3: with no --gains, ideal profile, 30 s (the tables' runs), case2's leak
    raises the eRMS by at least 15 % over case1 on vfs and on ramp (a fault that matters)."""
    from eha_analysis.metrics import tracking_metrics
    from eha_bringup.jit_engine import run
    from eha_bringup.scenarios import get_scenario
    sections = (system.profile_sections('ideal', 0),)
    g = gainsets.load(gainsets.resolve(None, 'ideal'), controller)
    for traj in ('vfs', 'ramp'):
        e = {}
        for case in ('case1', 'case2'):
            r = run(controller, get_scenario(traj, case), g, 30.0, sections=sections)
            e[case] = tracking_metrics(r.data['t'], r.e)['full']['erms']
        assert e['case2'] >= 1.15 * e['case1'], (controller, traj, e)
