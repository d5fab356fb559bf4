"""The five real node processes over topics: contract, determinism, agreement with the
in-process engine, fault service, live parameters, watchdogs, clean shutdown."""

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

from eha_common import qos
from eha_common import topics as node_io

DURATION = 2.5
STEPS = int(round(DURATION / 1e-3))


def _shm_files():
    from eha_bringup.bringup import dds_shm_files
    return dds_shm_files()


@pytest.fixture(scope='module')
def two_lockstep_runs(tmp_path_factory):
    bags = tmp_path_factory.mktemp('lockstep')
    shm_before = _shm_files()
    outcomes = [run_scenario('proposed', 'vfs', 'case2', duration=DURATION, bags_dir=str(bags),
                             bag_name=f'run{i}', progress=False) for i in range(2)]
    return outcomes, shm_before


def test_clean_run_and_shutdown(two_lockstep_runs):
    outcomes, shm_before = two_lockstep_runs
    for o in outcomes:
        assert o.returncode == 0, o.message
        assert set(o.exit_codes) == {'plant', 'mismatched_observer', 'matched_observer',
                                     'position_loop', 'force_loop', 'recorder'}
        assert all(code == 0 for code in o.exit_codes.values()), o.exit_codes
    # no orphans: nothing still runs with this run's parameter files
    for o in outcomes:
        for pid in filter(str.isdigit, os.listdir('/proc')):
            try:
                cmdline = Path(f'/proc/{pid}/cmdline').read_bytes().decode(errors='replace')
            except OSError:
                continue
            assert str(o.log_dir) not in cmdline, f'orphan process {pid}: {cmdline}'
    assert _shm_files() <= shm_before, 'Fast DDS shared-memory files left behind'


def test_every_contract_topic_with_type_and_rate(two_lockstep_runs):
    outcomes, _ = two_lockstep_runs
    data = load_bag(outcomes[0].bag_path)
    meta = yaml.safe_load((outcomes[0].bag_path / 'metadata.yaml').read_text())
    types = {e['topic_metadata']['name']: e['topic_metadata']['type']
             for e in meta['rosbag2_bagfile_information']['topics_with_message_count']}
    for topic in node_io.SAMPLED_TOPICS:
        assert types[topic] == 'sensor_msgs/msg/JointState', topic
        t = np.asarray(data.series[topic]['t'])
        assert len(t) == STEPS, topic
        assert np.allclose(np.diff(t), 1e-3, atol=1e-12), f'{topic} is not at 1 kHz sim time'
    assert types['/clock'] == 'rosgraph_msgs/msg/Clock'
    assert data.counts['/clock'] >= STEPS // 10


def test_lockstep_is_deterministic_and_matches_the_engine(two_lockstep_runs):
    outcomes, _ = two_lockstep_runs
    a, b = (load_bag(o.bag_path) for o in outcomes)
    for topic in node_io.SAMPLED_TOPICS:
        for key, values in a.series[topic].items():
            assert np.array_equal(np.asarray(values), np.asarray(b.series[topic][key])), \
                (topic, key)
    ref = run_in_process('proposed', get_scenario('vfs', 'case2'), duration=DURATION)
    z = np.asarray(a.series[node_io.STATE]['z'])
    assert len(z) == len(ref.z) == STEPS
    assert np.max(np.abs(z - ref.z)) <= 1e-9
    u = np.asarray(a.series[node_io.COMMAND]['u'])
    assert np.max(np.abs(u - ref.u)) <= 1e-9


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


def test_fault_service_and_live_parameters(make_system, probe, tmp_path, spin_until, call):
    bag = tmp_path / 'fault'
    sysm = make_system('proposed', 'vfs', 'case1', duration=6.0, bag_path=bag,
                       overrides={'fault.cf0': 3.5e-10})
    node = probe(sysm.domain_id)
    now = {'t': -1.0}
    node.create_subscription(Clock, node_io.CLOCK,
                             lambda m: now.update(t=qos.time_of(m.clock)), 10)
    assert spin_until(node, lambda: now['t'] >= 1.5, 60), 'the system did not reach t = 1.5 s'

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

    plant = sysm.procs['plant']
    assert plant.wait(120) == 0, plant.tail()
    codes = sysm.stop(0)
    assert all(c == 0 for c in codes.values()), codes
    data = load_bag(bag)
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
    sysm = make_system('proposed', 'vfs', 'case1', duration=30.0,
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
    sysm.stop(code)
    assert _shm_files() <= shm_before, 'the killed node\'s shared-memory files were removed'



def test_realtime_watchdog_zeroes_the_valve_and_bad_input_is_dropped(make_system, probe,
                                                                     spin_until):
    sysm = make_system('proposed', 'vfs', 'case1', mode='realtime', duration=30.0)
    plant = sysm.procs['plant']
    node = probe(sysm.domain_id)
    pub = node.create_publisher(JointState, node_io.COMMAND, qos.CONTROL_QOS)
    end = time.monotonic() + 60
    while 'progress' not in Path(plant.log_path).read_text() and time.monotonic() < end:
        time.sleep(0.2)
    bad = qos.vector_msg(node_io.COMMAND, 0.0, (0.0, 0.0, 0.0, 0.0))
    bad.position = [math.nan, 0.0, 0.0, 0.0]
    short = qos.vector_msg(node_io.COMMAND, 0.0, (0.0, 0.0, 0.0, 0.0))
    short.position = [1.0]
    spin_until(node, lambda: pub.get_subscription_count() >= 2, 10)
    for msg in (bad, short):
        pub.publish(msg)
    time.sleep(1.0)
    sysm.procs['force_loop'].signal(signal.SIGKILL)
    time.sleep(1.5)
    assert plant.alive(), 'the real-time plant keeps running without a controller'
    plant.signal(signal.SIGINT)
    assert plant.wait(20) == 0
    log = Path(plant.log_path).read_text()
    assert 'dropped command' in log, log
    assert 'valve set to 0' in log, log
    assert 'non-finite' in log or 'nan' in log.lower()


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
