"""The real nodes of the block table over topics, in both layouts (one process per block;
the composed eha_system): contract, determinism, agreement with the in-process engine for
every controller, fault service, live parameters, watchdogs, clean shutdown."""

import contextlib
import dataclasses
import math
import os
import signal
import time
from pathlib import Path

import numpy as np
import pytest
import yaml
from eha_analysis.bag import load_bag
from eha_bringup.bringup import run_scenario
from eha_bringup.engine import run_in_process
from eha_bringup.scenarios import get_scenario
from rcl_interfaces.msg import Parameter, ParameterType, ParameterValue
from rcl_interfaces.srv import GetParameters, SetParameters
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_srvs.srv import SetBool
from system_runs import CRAWL, finish_and_load, run_system

from eha_common import blocks, qos, registry
from eha_common import topics as node_io

DURATION = 1.5
STEPS = int(round(DURATION / 1e-3))
#: case2 with its fault brought forward into the short run (a plant-only parameter)
FAULT_T0 = 0.5
CONTROLLERS = tuple(c.name for c in registry.BUILTIN_CONTROLLERS)
LAYOUTS = ('processes', 'composed')


def _shm_files():
    from eha_bringup.domain import dds_shm_files
    return dds_shm_files()


def _stale_new_shm(before):
    """Fast DDS /dev/shm files created since ``before`` that no live process uses (what a
    run of ours would leave behind; other sessions' live processes may add files of their
    own meanwhile, which are in use)."""
    from eha_bringup.domain import _in_use
    new = _shm_files() - set(before)
    return new - _in_use(new)


@pytest.fixture(scope='module')
def lockstep_runs(tmp_path_factory):
    """One recorded lockstep run of vfs/case2 (fault at FAULT_T0) per controller and layout,
    plus a repeat of proposed/processes: {(controller, layout[, 'again']): (System, codes)}."""
    bags = tmp_path_factory.mktemp('lockstep')
    shm_before = _shm_files()
    runs = {}
    keys = [(c, lay) for c in CONTROLLERS for lay in LAYOUTS] + [('proposed', 'processes',
                                                                 'again')]
    for key in keys:
        name = '_'.join(key)
        runs[key] = run_system(key[0], 'vfs', 'case2', layout=key[1], duration=DURATION,
                               bag_path=bags / name, log_dir=bags / f'logs_{name}',
                               plant_overrides={'fault.t0': FAULT_T0})
    return runs, shm_before


def _bag(runs, key):
    sysm, codes = runs[key]
    assert all(c == 0 for c in codes.values()), (key, codes)
    assert not sysm.warning, sysm.warning
    return load_bag(sysm.bag_path)


def test_clean_run_and_shutdown(lockstep_runs):
    runs, shm_before = lockstep_runs
    for key, (sysm, codes) in runs.items():
        if sysm.layout == 'processes':
            assert set(codes) == {b.name for b in blocks.BLOCKS} | {'recorder'}, codes
        else:
            assert set(codes) == {'plant'}, codes   # the one eha_system process
        assert all(code == 0 for code in codes.values()), (key, codes)
        assert not sysm.warning, (key, sysm.warning)
        assert (sysm.bag_path / 'params.yaml').is_file()
    # no orphans: nothing still runs with these runs' parameter files
    for sysm, _ in runs.values():
        for pid in filter(str.isdigit, os.listdir('/proc')):
            try:
                cmdline = Path(f'/proc/{pid}/cmdline').read_bytes().decode(errors='replace')
            except OSError:
                continue
            assert str(sysm.log_dir) not in cmdline, f'orphan process {pid}: {cmdline}'
    assert not _stale_new_shm(shm_before), 'Fast DDS shared-memory files left behind'


@pytest.mark.parametrize('layout', LAYOUTS)
def test_every_contract_topic_with_type_and_rate(lockstep_runs, layout):
    runs, _ = lockstep_runs
    sysm, _ = runs[('proposed', layout)]
    data = _bag(runs, ('proposed', layout))
    meta = yaml.safe_load((sysm.bag_path / 'metadata.yaml').read_text())
    types = {e['topic_metadata']['name']: e['topic_metadata']['type']
             for e in meta['rosbag2_bagfile_information']['topics_with_message_count']}
    for topic in node_io.SAMPLED_TOPICS:
        assert types[topic] == 'sensor_msgs/msg/JointState', topic
        t = np.asarray(data.series[topic]['t'])
        assert len(t) == STEPS, topic
        assert np.allclose(np.diff(t), 1e-3, atol=1e-12), f'{topic} is not at 1 kHz sim time'
        assert data.counts[topic] == STEPS, topic
    assert types['/clock'] == 'rosgraph_msgs/msg/Clock'
    assert data.counts['/clock'] >= STEPS // 10
    # the plant-only override reached the plant: the fault starts at FAULT_T0
    truth = data.series[node_io.TRUTH]
    active = np.asarray(truth['fault_active']) > 0.5
    t = np.asarray(truth['t'])
    assert np.array_equal(active, t >= FAULT_T0 - 1e-12)


def _engine(controller):
    sc = get_scenario('vfs', 'case2')
    sc = dataclasses.replace(sc, fault=dataclasses.replace(sc.fault, t0=FAULT_T0))
    return run_in_process(controller, sc, duration=DURATION)


def _assert_same(a, b, what):
    for topic in node_io.SAMPLED_TOPICS:
        for key, values in a.series[topic].items():
            assert np.array_equal(np.asarray(values), np.asarray(b.series[topic][key])), \
                (what, topic, key)


@pytest.mark.parametrize('controller', CONTROLLERS)
def test_lockstep_equals_the_engine_in_both_layouts(lockstep_runs, controller):
    """Sample by sample, every value of every sampled topic, in both layouts, equals the
    in-process engine's (the same cores: exactly equal, at least to 1e-9 in z and u)."""
    runs, _ = lockstep_runs
    ref = _engine(controller)
    assert ref.fault_active[-1] > 0.5 and ref.fault_active[0] < 0.5
    for layout in LAYOUTS:
        data = _bag(runs, (controller, layout))
        z = np.asarray(data.series[node_io.STATE]['z'])
        u = np.asarray(data.series[node_io.COMMAND]['u'])
        assert len(z) == len(ref.z) == len(u) == STEPS
        assert np.max(np.abs(z - ref.z)) <= 1e-9, (controller, layout)
        assert np.max(np.abs(u - ref.u)) <= 1e-9, (controller, layout)
        # stamps: t_k = k Ts as sec + nanosec (exact to the ns), the engine's k * Ts
        assert np.allclose(np.asarray(data.series[node_io.STATE]['t']), ref.t, rtol=0,
                           atol=1e-12)
        for topic in node_io.SAMPLED_TOPICS:
            for name in node_io.FIELDS[topic]:
                got = np.asarray(data.series[topic][name])
                assert np.array_equal(got, ref.data[name]), (controller, layout, topic, name,
                                                             np.max(np.abs(got - ref.data[name])))


@pytest.mark.parametrize('controller', CONTROLLERS)
def test_the_two_layouts_record_identical_bags(lockstep_runs, controller):
    runs, _ = lockstep_runs
    _assert_same(_bag(runs, (controller, 'processes')), _bag(runs, (controller, 'composed')),
                 controller)


def test_lockstep_is_deterministic(lockstep_runs):
    runs, _ = lockstep_runs
    _assert_same(_bag(runs, ('proposed', 'processes')),
                 _bag(runs, ('proposed', 'processes', 'again')), 'repeat')


def test_controllers_differ(lockstep_runs):
    """The comparison above is not vacuous: the built-in controllers give different
    commands."""
    runs, _ = lockstep_runs
    u = {c: np.asarray(_bag(runs, (c, 'composed')).series[node_io.COMMAND]['u'])
         for c in CONTROLLERS}
    for a in CONTROLLERS:
        for b in CONTROLLERS:
            if a < b:
                assert np.max(np.abs(u[a] - u[b])) > 1e-3, (a, b)


def test_a_full_30_s_lockstep_run_loses_no_sample(tmp_path):
    """The whole canonical run, recorded: exactly one message per sampled topic per step
    (the recorder competes for the two cores with five nodes for 30 s)."""
    o = run_scenario('dbc', 'vfs', 'case2', bags_dir=str(tmp_path), bag_name='full',
                     progress=False)
    assert o.returncode == 0, o.message
    data = load_bag(o.bag_path)
    for topic in node_io.SAMPLED_TOPICS:
        assert data.counts[topic] == 30000, (topic, data.counts[topic])


def _param(name, value):
    if isinstance(value, float):
        pv = ParameterValue(type=ParameterType.PARAMETER_DOUBLE, double_value=value)
    else:
        pv = ParameterValue(type=ParameterType.PARAMETER_STRING, string_value=value)
    return Parameter(name=name, value=pv)


@pytest.mark.parametrize('layout', LAYOUTS)
def test_fault_service_and_live_parameters(make_system, probe, tmp_path, spin_until, call,
                                           pace, layout):
    bag = tmp_path / 'fault'
    # real time up to t = 1.5 s, then a crawl (CRAWL) until the last answer has come: the
    # run cannot end before the service calls below, however slow the machine is (the one
    # call that slows it has 4.5 s of wall time); then 2x to the end
    sysm = make_system('proposed', 'vfs', 'case1', duration=6.0, bag_path=bag, layout=layout,
                       plant_overrides={'fault.cf0': 3.5e-10, 'lockstep.max_speed': 1.0})
    node = probe(sysm.domain_id)
    now = {'t': -1.0}
    node.create_subscription(Clock, node_io.CLOCK,
                             lambda m: now.update(t=qos.time_of(m.clock)), 10)
    assert spin_until(node, lambda: now['t'] >= 1.5, 60), 'the system did not reach t = 1.5 s'
    pace(node, CRAWL)

    fault = node.create_client(SetBool, node_io.INJECT_FAULT)
    res = call(node, fault, SetBool.Request(data=True))
    assert res.success and 'started at t =' in res.message
    res = call(node, fault, SetBool.Request(data=True))
    assert not res.success and 'already active' in res.message

    setp = node.create_client(SetParameters, '/position_loop/set_parameters')
    getp = node.create_client(GetParameters, '/position_loop/get_parameters')
    for bad in (_param('gains.k1', -5.0), _param('gains.k1', math.nan),
                _param('controller', 'nope')):
        result = call(node, setp, SetParameters.Request(parameters=[bad])).results[0]
        assert not result.successful and result.reason, bad
    got = call(node, getp, GetParameters.Request(names=['gains.k1', 'controller'])).values
    assert got[0].double_value == 50.0 and got[1].string_value == 'proposed'
    ok = call(node, setp, SetParameters.Request(parameters=[_param('gains.k1', 45.0)]))
    assert ok.results[0].successful
    got = call(node, getp, GetParameters.Request(names=['gains.k1'])).values
    assert got[0].double_value == 45.0
    pace(node, 2.0)

    data = finish_and_load(sysm, bag)
    import re
    speed = re.findall(r'run complete: .*\(([0-9.]+)x real time\)',
                       Path(sysm.procs['plant'].log_path).read_text())
    assert speed and float(speed[-1]) <= 2.05, speed     # lockstep.max_speed held
    truth = data.series[node_io.TRUTH]
    t = np.asarray(truth['t'])
    active = np.asarray(truth['fault_active']) > 0.5
    assert active.any() and not active[t < 1.5].any(), 'fault onset is the service call'
    t0 = t[np.argmax(active)]
    assert np.all(active[t >= t0]), 'the fault stays on once injected'
    cf = np.asarray(truth['cf'])
    assert cf[-1] > 0.9 * 3.5e-10
    # sigma2_hat follows sigma2 through the fault: by eq. (21) the estimate is sigma2 seen
    # through a first-order low-pass at kappa2, so compare it with exactly that
    s2 = np.asarray(truth['sigma2'])
    s2_hat = np.asarray(data.series[node_io.SIGMA2]['sigma2_hat'])
    a = math.exp(-5.5e-3)
    lowpass = np.zeros_like(s2)
    for k in range(1, len(s2)):
        lowpass[k] = a * lowpass[k - 1] + (1.0 - a) * s2[k]
    late = t >= t0 + 1.0
    before = (t > t0 - 1.0) & (t < t0)
    assert np.sqrt(np.mean(s2[late] ** 2)) > 3 * np.sqrt(np.mean(s2[before] ** 2)), \
        'the fault changes sigma2'
    err = np.sqrt(np.mean((s2_hat[late] - lowpass[late]) ** 2))
    assert err < 0.1 * np.sqrt(np.mean(s2[late] ** 2)), err


def test_killed_controller_stops_the_lockstep_plant_with_an_error(make_system):
    sysm = make_system('proposed', 'vfs', 'case1', duration=30.0, layout='processes',
                       plant_overrides={'lockstep.command_timeout': 2.0})
    plant = sysm.procs['plant']
    end = time.monotonic() + 60
    while 'progress' not in Path(plant.log_path).read_text() and time.monotonic() < end:
        time.sleep(0.2)
    shm_before = _shm_files()
    sysm.procs['force_loop'].signal(signal.SIGKILL)
    code = plant.wait(30)
    log = Path(plant.log_path).read_text()
    assert code == 1, log
    assert 'no command for step' in log and node_io.COMMAND in log
    # the message names the node that should have sent it (the block table's writer); the
    # graph lists it as gone once DDS notices (a SIGKILLed participant lingers until its
    # lease expires), and the bringup names the dead process at once (test_bringup_safety)
    assert 'from force_loop on /eha/force_loop/command' in log, log
    sysm.stop(code)
    assert not _stale_new_shm(shm_before), 'the killed node\'s shared-memory files remain'



def _sched_of(pid):
    """{thread id: (policy, allowed CPUs)} of every thread of a process."""
    out = {}
    for tid in os.listdir(f'/proc/{pid}/task'):
        with contextlib.suppress(OSError):
            out[int(tid)] = (os.sched_getscheduler(int(tid)),
                             frozenset(os.sched_getaffinity(int(tid))))
    return out


@pytest.mark.parametrize('sched', ['auto', 'normal'])
def test_lockstep_processes_run_as_scheduled_down_to_their_dds_threads(make_system, sched):
    """eha_bringup.scheduling's plan reaches every process and every thread it starts
    (Fast DDS's included): auto, SCHED_BATCH pinned by cpu_group; normal, the defaults."""
    sysm = make_system('proposed', 'vfs', 'case1', duration=30.0, layout='processes',
                       sched=sched, plant_overrides={'lockstep.max_speed': 1.0})
    plant = sysm.procs['plant']
    end = time.monotonic() + 60
    while 'progress' not in Path(plant.log_path).read_text() and time.monotonic() < end:
        time.sleep(0.2)
    assert 'progress' in Path(plant.log_path).read_text(), 'the run did not start'
    mine = (os.sched_getscheduler(0), frozenset(os.sched_getaffinity(0)))
    for name, proc in sysm.procs.items():
        plan = sysm.scheduling.get(name)
        if sched == 'normal':
            assert plan is None
            want = mine
        else:
            want = (os.SCHED_BATCH, frozenset(plan.cpus) if plan.cpus else mine[1])
        threads = _sched_of(proc.popen.pid)
        assert len(threads) > 3, (name, threads)          # the DDS threads have started
        assert set(threads.values()) == {want}, (name, threads, want)
    if sched == 'auto' and len(mine[1]) >= 2:
        cpus = {n: _sched_of(p.popen.pid)[p.popen.pid][1] for n, p in sysm.procs.items()}
        assert cpus['plant'] == cpus['force_loop'] == cpus['position_loop']
        assert not cpus['plant'] & cpus['matched_observer']


def test_realtime_watchdog_zeroes_the_valve_and_bad_input_is_dropped(make_system, probe,
                                                                     spin_until):
    # the OS's default scheduling: at SCHED_FIFO the seven processes take ~95 % of both
    # cores (docs/performance.md section 4), and this test's probe, at normal priority,
    # then needed more than 20 s to discover the command's readers on a loaded machine
    # (a fresh-clone CI with a CPU hog); nothing checked here depends on the priorities
    sysm = make_system('proposed', 'vfs', 'case1', mode='realtime', duration=30.0,
                       layout='processes', sched='normal')
    plant = sysm.procs['plant']
    node = probe(sysm.domain_id)
    pub = node.create_publisher(JointState, node_io.COMMAND, qos.CONTROL_QOS)
    end = time.monotonic() + 60
    while 'progress' not in Path(plant.log_path).read_text() and time.monotonic() < end:
        time.sleep(0.2)
    # a writer holding the run key sends a non-finite command (dropped as bad input); an
    # unsigned, wrongly sized one is refused as foreign
    key = node_io.run_key(sysm.run_key)
    bad = node_io.encode_vector(node_io.COMMAND, 0.0, (math.nan, 0.0, 0.0, 0.0), key)
    short = qos.vector_msg(node_io.COMMAND, 0.0, (0.0, 0.0, 0.0, 0.0))
    short.position = [1.0]
    readers = len(blocks.readers_of(node_io.COMMAND))      # the plant among them
    assert spin_until(node, lambda: pub.get_subscription_count() >= readers, 20)
    for msg in (bad, short):
        pub.publish(msg)
    time.sleep(1.0)
    sysm.procs['force_loop'].signal(signal.SIGKILL)
    time.sleep(1.5)
    assert plant.alive(), 'the real-time plant keeps running without a controller'
    plant.signal(signal.SIGINT)
    # exit 3: a foreign writer (the probe) touched the command topic, and it says so
    assert plant.wait(20) == 3
    log = Path(plant.log_path).read_text()
    assert 'dropped message on /eha/force_loop/command' in log, log
    assert 'non-finite' in log
    assert 'foreign writer on /eha/force_loop/command: test_probe' in log, log
    assert 'not signed' in log or 'unsigned' in log, log
    assert 'valve set to 0' in log, log


def test_eha_run_command_records_and_prints_the_scores(tmp_path):
    import subprocess
    import sys
    cmd = [sys.executable, '-m', 'eha_bringup.cli', 'run', '--controller', 'bsmcdo',
           '--trajectory', 'ramp', '--case', 'case1', '--duration', '1.5', '--quiet',
           '--bags-dir', str(tmp_path), '--bag', 'cli_run']
    res = subprocess.run(cmd, capture_output=True, text=True, timeout=180)
    assert res.returncode == 0, res.stdout + res.stderr
    assert 'eRMS [mm]' in res.stdout and 'bsmcdo' in res.stdout
    assert (tmp_path / 'cli_run' / 'metadata.yaml').is_file()
    assert (tmp_path / 'cli_run' / 'params.yaml').is_file()
    for bad in (['--duration', '-1'], ['--set', 'gains.k1=-3'], ['--set', 'nope=1'],
                ['--controller', 'pid']):
        res = subprocess.run([sys.executable, '-m', 'eha_bringup.cli', 'run', *bad],
                             capture_output=True, text=True, timeout=60)
        assert res.returncode == 2, (bad, res.stderr)
        assert len(res.stderr.strip().splitlines()) == 1 and 'Traceback' not in res.stderr


def test_composed_with_a_block_and_the_recorder_in_other_processes(tmp_path, monkeypatch):
    """eha_system --exclude force_loop, the force loop in a process of its own (as
    ``ros2 run eha_controller force_loop_node`` starts it) and the recorder in a third: the
    composed process delivers in-process (eha_common.intra) and still publishes over DDS
    what the outside force loop and recorder read, and reads the command over DDS; the bag
    equals the in-process engine's run."""
    from eha_bringup import layouts
    force_loop = blocks.block('force_loop')

    def processes(layout, record):
        assert layout == 'composed' and record
        return [(blocks.RECORDER.package, blocks.RECORDER.executable, 'recorder', []),
                ('eha_bringup', 'eha_system', None, ['--exclude', 'force_loop']),
                (force_loop.package, force_loop.executable, force_loop.name, [])]
    monkeypatch.setattr(layouts, 'processes', processes)
    sysm, codes = run_system('proposed', 'vfs', 'case2', duration=DURATION,
                             bag_path=tmp_path / 'bag', log_dir=tmp_path / 'logs',
                             plant_overrides={'fault.t0': FAULT_T0})
    assert set(codes) == {'plant', 'force_loop', 'recorder'}, codes
    assert all(c == 0 for c in codes.values()), codes
    data = load_bag(sysm.bag_path)
    ref = _engine('proposed')
    for topic in node_io.SAMPLED_TOPICS:
        assert data.counts[topic] == STEPS, topic
        for name in node_io.FIELDS[topic]:
            assert np.array_equal(np.asarray(data.series[topic][name]), ref.data[name]), \
                (topic, name)
