"""A controller is pluggable: a throw-away package that registers a plain PD force loop
through the ``eha.controllers`` entry-point group is, with no other file changed, a
controller of ``eha sim``, of the nodes (``eha run``, both layouts' executables load it),
of ``eha score`` (its label) and of ``eha compare``. Its ``pd`` runs on the Python engine
(its law declares no jitted step); ``pdfast``, the same PD law written as a ``@jitable``
function that its class declares (``jit_law``), runs on the jitted closed loop with no edit
to the repository (asserted: the fallback is never taken and the kernel calls the plug-in's
function), equals the Python engine bit for bit, is tuned by ``eha tune`` (its
``ControllerEntry.tunable``) and runs through the nodes in lockstep with the engine's error.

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
        pdfast = "eha_pd_plugin:FAST"

        [tool.setuptools]
        packages = ["eha_pd_plugin"]
        ''',
    'eha_pd_plugin/__init__.py': '''
        """Test plug-in: the NTSMC position loop with a plain PD force loop."""

        from eha_common.registry import ControllerEntry

        ENTRY = ControllerEntry(name='pd', label='PD', outer='eha_controller.ntsmc:NTSMCOuter',
                                inner='eha_pd_plugin.law:PDInner', uses_observers=False,
                                description='plain PD on the force error (test plug-in)')
        FAST = ControllerEntry(name='pdfast', label='PD fast',
                               outer='eha_controller.ntsmc:NTSMCOuter',
                               inner='eha_pd_plugin.fast:PDFastInner', uses_observers=False,
                               tunable=('k1', 'gamma1', 'k3'),
                               description='the PD force loop, jitable (test plug-in)')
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
    'eha_pd_plugin/fast.py': '''
        """The PD force loop with its step a @jitable function, declared to the jitted closed
        loop (jit_law): u = sat(-(kp e3 + KD de3/dt)), kp = 4e-6 k3 (1e-4 V/N at k3 = 25)."""

        from eha_controller.actor_critic import InnerOutput
        from eha_plant.jit import JitStep, jitable

        KD = 1e-7     # V s/N


        @jitable
        def pd_law(g, Ts, first, e3_prev, F, alpha2):
            e3 = F - alpha2
            de3 = 0.0 if first else (e3 - e3_prev) / Ts
            u = max(-g.u_max, min(g.u_max, -(4e-6 * g.k3 * e3 + KD * de3)))
            return u, e3, False, e3


        class PDFastInner:
            def __init__(self, gains, params, Ts):
                self.gains, self.params, self.Ts = gains, params, float(Ts)
                self.first, self.e3_prev = True, 0.0

            def step(self, t, z, v, F, outer_prev, sigma2_hat_prev):
                u, e3, self.first, self.e3_prev = pd_law(self.gains, self.Ts, self.first,
                                                         self.e3_prev, float(F),
                                                         float(outer_prev[0]))
                return InnerOutput(u, e3, 0.0, 0.0)

            def jit_law(self):
                return JitStep(pd_law, ('gains', 'Ts', 'first', 'e3_prev', 'F', 'alpha2'),
                               ('u', 'e3', 'first', 'e3_prev'),
                               params={'gains': self.gains, 'Ts': self.Ts},
                               state={'first': self.first, 'e3_prev': self.e3_prev})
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
    for name in ('__init__.py', 'law.py', 'fast.py'):
        (target / 'eha_pd_plugin' / name).write_text((src / 'eha_pd_plugin' / name).read_text())
    info = target / DIST_INFO
    info.mkdir(exist_ok=True)
    (info / 'METADATA').write_text('Metadata-Version: 2.1\nName: eha-pd-plugin\nVersion: 0.1\n')
    (info / 'entry_points.txt').write_text('[eha.controllers]\npd = eha_pd_plugin:ENTRY\n'
                                           'pdfast = eha_pd_plugin:FAST\n')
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
    assert res.stdout.strip().split(',')[-2:] == ['pd', 'pdfast'], (how, res.stdout)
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


#: in the plug-in's environment: ``eha sim`` with the Python engine refused (the fallback
#: raises), the kernel that ran, and the jitted run against the engine's
FAST_SIM = r'''
import json
import numpy as np
from eha_bringup import engine, jit_engine
from eha_bringup.cli import main
from eha_bringup.scenarios import get_scenario

python_engine = engine.run_in_process


def refuse(*args, **kwargs):
    raise AssertionError('the Python engine ran: the jitted path was not taken')


engine.run_in_process = refuse
try:
    main(['sim', '--controller', 'pdfast', '--duration', '1', '--json'])
except SystemExit as e:
    assert not e.code, e.code
engine.run_in_process = python_engine
k = jit_engine.last_kernel
sc = get_scenario('vfs', 'case2')
a = python_engine('pdfast', sc, None, 1.0)
b = jit_engine.run('pdfast', sc, None, 1.0, fallback=False)
print('---')
print(json.dumps({
    'kernel_calls_plugin': 'from eha_pd_plugin.fast import pd_law as' in k.source,
    'same': all(np.array_equal(a.data[n], b.data[n]) for n in ('t', 'z_d', 'z_true', 'u')),
    'moves': float(np.ptp(b.data['z_true'])),
    'pd_slow': jit_engine.unsupported('pd', jit_engine.prepare('pd', sc)[2]),
    'pdfast_slow': jit_engine.unsupported('pdfast', jit_engine.prepare('pdfast', sc)[2]),
}))
'''


def test_a_plugin_with_jitable_laws_runs_fast_tunes_and_runs_lockstep(plugin_env):
    env, root = plugin_env
    res = subprocess.run([sys.executable, '-c', FAST_SIM], env=env, capture_output=True,
                         text=True, timeout=600)
    assert res.returncode == 0, res.stdout[-3000:] + res.stderr[-3000:]
    sim_text, _, check_text = res.stdout.rpartition('---\n')
    sim = json.loads(sim_text)
    check = json.loads(check_text)
    assert sim['controller'] == 'pdfast'
    erms = sim['metrics']['full']['erms']
    assert math.isfinite(erms) and 0.0 < erms < 50.0, sim
    assert check['kernel_calls_plugin'] and check['same'] and check['moves'] > 0, check
    assert check['pdfast_slow'] is None, check
    assert 'PDInner declares no jitted step' in check['pd_slow'], check

    # tuned: the search runs on the fast path and writes a gain file eha sim reads
    out = root / 'gains_pdfast.yaml'
    _eha(env, 'tune', '--controller', 'pdfast', '--rounds', '1', '--draws', '1',
         '--workers', '1', '--out', str(out), '--quiet', timeout=900)
    tuned = yaml.safe_load(out.read_text())
    assert set(_leaves(tuned)) >= {'k1', 'gamma1', 'k3'}, tuned
    again = json.loads(_eha(env, 'sim', '--controller', 'pdfast', '--duration', '1',
                            '--gains', str(out), '--json'))
    assert math.isfinite(again['metrics']['full']['erms'])

    # through the nodes in lockstep (composed): the engine's eRMS
    bags = root / 'bags_fast'
    _eha(env, 'run', '--controller', 'pdfast', '--duration', '1', '--bags-dir', str(bags),
         '--bag', 'pdfast_run', '--quiet')
    bag = bags / 'pdfast_run'
    assert all(n == 0 for n in missing_samples(bag, 1000).values())
    scores = json.loads(_eha(env, 'score', str(bag), '--json'))
    assert [s['controller'] for s in scores] == ['pdfast']
    assert _found_close(scores[0]['tracking']['full'], erms), (erms, scores[0]['tracking'])


def _leaves(obj):
    """Every key of a nested dict (a gain file's gain names, whatever its nesting)."""
    if isinstance(obj, dict):
        for k, v in obj.items():
            yield str(k).split('.')[-1]
            yield from _leaves(v)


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
