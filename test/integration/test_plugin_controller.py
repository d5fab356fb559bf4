"""A controller is pluggable: a throw-away package that registers a plain PD force loop
through the ``eha.controllers`` entry-point group is, with no other file changed, a
controller of ``eha sim``, of the nodes (``eha run``, both layouts' executables load it),
of ``eha score`` (its label) and of ``eha compare``.

The package is installed into a temporary ``--target`` directory put on PYTHONPATH of the
commands this test starts (the venv is not modified; the pytest process's registry is not
touched either).
"""

import json
import math
import os
import subprocess
import sys
import textwrap

import pytest
import yaml
from eha_analysis.bag import missing_samples

from eha_common import topics as T

PACKAGE = {
    'pyproject.toml': '''
        [build-system]
        requires = ["setuptools"]
        build-backend = "setuptools.build_meta"

        [project]
        name = "eha-pd-plugin"
        version = "0.1"

        [project.entry-points."eha.controllers"]
        pd = "eha_pd_plugin:ENTRY"

        [tool.setuptools]
        packages = ["eha_pd_plugin"]
        ''',
    'eha_pd_plugin/__init__.py': '''
        """Test plug-in: the NTSMC position loop with a plain PD force loop."""

        from eha_common.registry import ControllerEntry

        ENTRY = ControllerEntry(name='pd', label='PD', outer='eha_controller.ntsmc:NTSMCOuter',
                                inner='eha_pd_plugin.law:PDInner', uses_observers=False,
                                description='plain PD on the force error (test plug-in)')
        ''',
    'eha_pd_plugin/law.py': '''
        """u = sat(-(KP e3 + KD de3/dt)) with e3 = F - alpha2: a plain PD force loop."""

        from eha_controller.actor_critic import InnerOutput

        KP = 1e-4     # V/N
        KD = 1e-7     # V s/N


        class PDInner:
            def __init__(self, gains, params, Ts):
                self.gains, self.params, self.Ts = gains, params, float(Ts)
                self.e3_prev = None

            def step(self, t, z, v, F, outer_prev, sigma2_hat_prev):
                assert sigma2_hat_prev == 0.0   # uses_observers=False: no estimate
                e3 = float(F) - float(outer_prev[0])
                de3 = 0.0 if self.e3_prev is None else (e3 - self.e3_prev) / self.Ts
                self.e3_prev = e3
                u_max = self.gains.u_max
                u = max(-u_max, min(u_max, -(KP * e3 + KD * de3)))
                return InnerOutput(u, e3, 0.0, 0.0)
        ''',
}
DIST_INFO = 'eha_pd_plugin-0.1.dist-info'


def _install(src, target):
    """pip install --target (isolated build: the venv's setuptools has no bdist_wheel);
    without a usable build backend, the two files importlib.metadata reads of an installed
    distribution, written by hand (what pip would have put there)."""
    res = subprocess.run([sys.executable, '-m', 'pip', 'install', '-q', '--no-deps',
                          '--no-input', '--target', str(target), str(src)],
                         capture_output=True, text=True, timeout=300)
    if res.returncode == 0 and (target / DIST_INFO / 'entry_points.txt').is_file():
        return 'pip'
    target.mkdir(parents=True, exist_ok=True)
    (target / 'eha_pd_plugin').mkdir(exist_ok=True)
    for name in ('__init__.py', 'law.py'):
        (target / 'eha_pd_plugin' / name).write_text((src / 'eha_pd_plugin' / name).read_text())
    info = target / DIST_INFO
    info.mkdir(exist_ok=True)
    (info / 'METADATA').write_text('Metadata-Version: 2.1\nName: eha-pd-plugin\nVersion: 0.1\n')
    (info / 'entry_points.txt').write_text('[eha.controllers]\npd = eha_pd_plugin:ENTRY\n')
    return 'by hand: ' + (res.stderr.strip().splitlines() or ['pip failed'])[-1]


@pytest.fixture(scope='module')
def plugin_env(tmp_path_factory):
    root = tmp_path_factory.mktemp('plugin')
    src = root / 'src'
    for name, text in PACKAGE.items():
        path = src / name
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(textwrap.dedent(text).lstrip())
    target = root / 'site'
    how = _install(src, target)
    env = dict(os.environ)
    env['PYTHONPATH'] = os.pathsep.join(filter(None, [str(target), env.get('PYTHONPATH')]))
    res = subprocess.run([sys.executable, '-c', 'from eha_common import registry; '
                          'print(",".join(registry.controller_names()))'],
                         env=env, capture_output=True, text=True, timeout=60)
    assert res.returncode == 0, res.stderr
    assert res.stdout.strip().split(',')[-1] == 'pd', (how, res.stdout)
    return env, root


def _eha(env, *args, timeout=300):
    res = subprocess.run([sys.executable, '-m', 'eha_bringup.cli', *args], env=env,
                         capture_output=True, text=True, timeout=timeout)
    assert res.returncode == 0, (args, res.stdout[-3000:], res.stderr[-3000:])
    return res.stdout


def test_not_a_controller_without_the_plugin():
    res = subprocess.run([sys.executable, '-m', 'eha_bringup.cli', 'sim', '--controller',
                          'pd', '--duration', '1'], capture_output=True, text=True, timeout=60)
    assert res.returncode == 2, res.stdout + res.stderr


def test_the_plugin_runs_in_sim_run_score_and_compare(plugin_env):
    env, root = plugin_env
    # in-process engine
    sim = json.loads(_eha(env, 'sim', '--controller', 'pd', '--duration', '1', '--json'))
    assert sim['controller'] == 'pd'
    erms = sim['metrics']['full']['erms']
    assert math.isfinite(erms) and 0.0 < erms < 50.0, sim

    # through the nodes, one process per block (each executable loads the entry point),
    # recorded
    bags = root / 'bags'
    _eha(env, 'run', '--controller', 'pd', '--duration', '1', '--layout', 'processes',
         '--bags-dir', str(bags), '--bag', 'pd_run', '--quiet')
    bag = bags / 'pd_run'
    assert (bag / 'metadata.yaml').is_file()
    assert all(n == 0 for n in missing_samples(bag, 1000).values())
    assert set(missing_samples(bag, 1000)) >= set(T.SAMPLED_TOPICS)
    meta = yaml.safe_load((bag / 'metadata.yaml').read_text())
    assert meta['rosbag2_bagfile_information']['custom_data']['controller'] == 'pd'

    # scored: the table's column is the controller, the bag's eRMS is the engine's
    # (lockstep = engine); the figures' legends take the registry's label
    table = _eha(env, 'score', str(bag), '--plots', str(root / 'plots'))
    assert '| pd |' in table, table
    assert list((root / 'plots').glob('*.png'))
    scores = json.loads(_eha(env, 'score', str(bag), '--json'))
    assert [s['controller'] for s in scores] == ['pd']
    assert not scores[0]['warnings'] and not scores[0]['missing_topics'], scores[0]
    assert _found_close(scores[0]['tracking']['full'], erms), (erms, scores[0]['tracking'])
    res = subprocess.run([sys.executable, '-c', 'from eha_common import registry; '
                          'print(registry.label("pd"))'], env=env, capture_output=True,
                         text=True, timeout=60)
    assert res.stdout.strip() == 'PD', res.stdout + res.stderr

    # compared with a built-in through the nodes
    rep = root / 'rep'
    _eha(env, 'compare', '--controllers', 'pd', 'proposed', '--duration', '1',
         '--trajectories', 'vfs', '--cases', 'case1', '--out', str(rep), timeout=600)
    report = (rep / 'report.md').read_text()
    assert 'pd' in report and 'proposed' in report, report
    assert len(list((rep / 'bags').iterdir())) == 2


def _found_close(obj, value, rel=1e-9):
    """Whether a number within ``rel`` of ``value`` occurs anywhere in ``obj``."""
    if isinstance(obj, dict):
        return any(_found_close(v, value, rel) for v in obj.values())
    if isinstance(obj, list):
        return any(_found_close(v, value, rel) for v in obj)
    if isinstance(obj, float):
        return math.isfinite(obj) and abs(obj - value) <= rel * abs(value)
    return False


def test_the_venv_is_not_modified(plugin_env):
    """The plug-in lives only in the temporary target directory."""
    import importlib.metadata
    import importlib.util
    assert importlib.util.find_spec('eha_pd_plugin') is None
    assert 'pd' not in {ep.name for ep in importlib.metadata.entry_points(
        group='eha.controllers')}
