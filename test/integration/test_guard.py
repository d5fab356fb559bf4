"""Issue #11: nothing hijacks the valve. A foreign writer on the control chain is refused
and reported, and a lockstep run it touched does not end with exit 0; in real time a dead
input makes the force loop command its safe output (valve 0) within two periods."""

import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from system_runs import CRAWL, run_system

HERE = Path(__file__).resolve().parent


def _start_intruder(sysm, topic):
    env = dict(os.environ, ROS_DOMAIN_ID=str(sysm.domain_id))
    env.pop('EHA_RUN_KEY', None)                       # the intruder does not hold the key
    log = open(Path(sysm.log_dir) / 'intruder.out', 'w')   # noqa: SIM115 (the child's)
    return subprocess.Popen([sys.executable, str(HERE / 'foreign_writer.py'), topic], env=env,
                            stdout=log, stderr=subprocess.STDOUT, start_new_session=True)


def _composed_without(monkeypatch, name):
    """Real time that holds 1 kHz here: the composed layout (with its recorder), and the block
    ``name`` in a process of its own, as ``ros2 run`` starts it, so that it can die alone and
    its readers and writers meet it over DDS. (The processes layout does not hold 1 kHz on
    this 2-core machine, with a recorder least of all: docs/performance.md.)"""
    from eha_bringup import layouts
    from eha_common import blocks
    block = blocks.block(name)

    def processes(layout, record):
        assert layout == 'composed'
        return [('eha_bringup', 'eha_system', None,
                 (['--record'] if record else []) + ['--exclude', name]),
                (block.package, block.executable, block.name, [])]
    monkeypatch.setattr(layouts, 'processes', processes)


def _lines_of(log, node):
    """The lines of a composed process's log that ``node`` wrote."""
    return '\n'.join(line for line in log.splitlines() if f'[{node}]' in line)


def _logs(sysm):
    return '\n'.join(p.read_text() for p in Path(sysm.log_dir).glob('*.log'))


@pytest.mark.parametrize('layout', ['composed', 'processes'])
@pytest.mark.parametrize('topic', ['/eha/force_loop/command', '/eha/state'])
def test_foreign_writer_is_refused_reported_and_fails_the_run(tmp_path, layout, topic, probe,
                                                             pace):
    from eha_analysis.bag import load_bag
    from eha_bringup.engine import run_in_process
    from eha_bringup.scenarios import get_scenario
    intruder = {}

    def during(sysm, state):
        if 'p' not in intruder and state['t'] >= 0.0:
            # the plant crawls (CRAWL) from the intruder's start until it has been seen, so
            # the run cannot end first however slow the machine is; then 2x to the end
            node = probe(sysm.domain_id)
            pace(node, CRAWL)
            intruder['p'] = _start_intruder(sysm, topic)
            intruder['t'] = time.monotonic()
            end = time.monotonic() + 120
            while ('foreign writer on ' + topic not in _logs(sysm)
                   and time.monotonic() < end):
                time.sleep(0.1)
            pace(node, 2.0)
    try:
        sysm, codes = run_system('proposed', 'vfs', 'case1', bag_path=tmp_path / 'bag',
                                 duration=4.0, layout=layout, during=during,
                                 log_dir=tmp_path / 'logs',
                                 plant_overrides={'lockstep.max_speed': 1.0})
    finally:
        if 'p' in intruder:
            intruder['p'].kill()
            intruder['p'].wait(10)
    logs = _logs(sysm)
    intruder_out = (Path(sysm.log_dir) / 'intruder.out').read_text()
    assert 'foreign writer on ' + topic in logs, (logs[-3000:], intruder_out[-2000:])
    assert 'intruder' in logs
    # not exit 0: the chain was touched (exit code 3 of every node that reads the topic)
    assert any(c == 3 for c in codes.values()), codes
    # and nothing it sent was used: the recorded run equals the engine
    data = load_bag(tmp_path / 'bag')
    ref = run_in_process('proposed', get_scenario('vfs', 'case1'), duration=4.0)
    z = data.series['/eha/state']['z']
    assert len(z) == len(ref.z)
    assert np.max(np.abs(np.asarray(z) - ref.z)) <= 1e-9


def test_realtime_dead_position_loop_makes_the_valve_safe_within_two_periods(tmp_path,
                                                                            make_system,
                                                                            monkeypatch):
    _composed_without(monkeypatch, 'position_loop')
    sysm = make_system('proposed', 'vfs', 'case1', mode='realtime', duration=30.0,
                       layout='composed', bag_path=tmp_path / 'bag')
    plant = sysm.procs['plant']               # the composed process

    def sim_time():                           # of the plant's last progress line [s]
        t = re.findall(r'progress: t = ([0-9.]+) s', Path(plant.log_path).read_text())
        return float(t[-1]) if t else 0.0
    end = time.monotonic() + 60
    while sim_time() < 1.0 and time.monotonic() < end:   # well past the start-up
        time.sleep(0.05)
    os.kill(sysm.procs['position_loop'].popen.pid, signal.SIGKILL)
    time.sleep(1.5)                      # the real-time plant and force loop go on
    assert plant.alive()
    sysm.stop()
    force_log = _lines_of((Path(sysm.log_dir) / 'system.log').read_text(), 'force_loop')
    assert 'is stale' in force_log and 'safe output' in force_log, force_log[-2000:]
    # the input was found stale when it was realtime.stale_periods old (one more on a
    # loaded machine, where the real-time force loop may skip a state); a real-time block
    # may also see an input stale for a few periods before the kill (a late position loop,
    # or at the start), and a repeated warning is rate-limited, so the episode is dated by
    # the bag: the position loop's last recorded output is its last step, and from
    # stale_periods + 1 steps after it every command the force loop sent is the safe one
    found = re.findall(r'input desired \S+ is stale: (\d+) periods old at step (\d+)',
                       force_log)
    assert found, force_log[-2000:]
    from eha_common.params import COMMON_PARAMS
    limit = next(p.default for p in COMMON_PARAMS if p.name == 'realtime.stale_periods')
    assert any(limit <= int(age) <= limit + 1 for age, _ in found), found
    from eha_analysis import bag as bagmod
    from eha_common import topics as T
    bag = bagmod.open_bag(tmp_path / 'bag')
    commands, desired = [], []
    for topic, _type, _t, raw in bagmod.iter_raw(bag, topics=[T.COMMAND, T.DESIRED_FORCE]):
        ns, values = T.decode_vector(topic, raw)
        (commands if topic == T.COMMAND else desired).append((round(ns / 1e6), values[0]))
    k_last = max(k for k, _ in desired)
    assert k_last > 500, k_last                 # the loop ran well past the start-up
    after = [(k, u) for k, u in commands if k > k_last + limit + 1]
    assert after, 'no command recorded after the position loop died'
    assert all(u == 0.0 for _, u in after), after[:10]


def test_realtime_far_future_stamps_are_refused_and_the_chain_goes_on(make_system, probe,
                                                                      spin_until, monkeypatch):
    """One command stamped t = 100000 s with u = 10 V and one state stamped t = 100000 s,
    both signed with the run key (a writer that holds it): neither is used. The force loop
    runs in a process of its own, so that the plant reads the command, and the force loop the
    state, over DDS, where the probe's samples arrive."""
    from sensor_msgs.msg import JointState

    from eha_common import qos
    from eha_common import topics as T
    _composed_without(monkeypatch, 'force_loop')
    sysm = make_system('proposed', 'vfs', 'case1', mode='realtime', duration=8.0,
                       layout='composed')
    plant = sysm.procs['plant']               # the composed process
    end = time.monotonic() + 60
    while 'progress' not in Path(plant.log_path).read_text() and time.monotonic() < end:
        time.sleep(0.1)
    key = T.run_key(sysm.run_key)
    node = probe(sysm.domain_id)
    cmd = node.create_publisher(JointState, T.COMMAND, qos.REALTIME_CONTROL_QOS)
    state = node.create_publisher(JointState, T.STATE, qos.REALTIME_CONTROL_QOS)
    from eha_common import blocks
    # over DDS: every reader of the command (the force loop, its writer, is outside); of the
    # state, the force loop only (the composed nodes read it in-process)
    assert spin_until(node, lambda: cmd.get_subscription_count() >= len(
        blocks.readers_of(T.COMMAND)) and state.get_subscription_count() >= 1, 20)
    cmd.publish(T.encode_vector(T.COMMAND, 100000.0, (10.0, 0.0, 0.0, 0.0), key))
    state.publish(T.encode_state(100000.0, 1e300, 0.0, 0.0, key=key))
    assert plant.wait(60) in (0, 3)       # 3: the probe is a foreign writer (reported)
    log = _lines_of(Path(plant.log_path).read_text(), 'plant')
    assert 'command stamped for step 100000000' in log and 'refused' in log, log[-2000:]
    assert 'steps=8000' in log, log[-1500:]            # the chain went on to the end
    force_log = (Path(sysm.log_dir) / 'force_loop.log').read_text()
    assert 'stamped for step 100000000 refused' in force_log, force_log[-1500:]
    sysm.stop(plant.wait(1))
