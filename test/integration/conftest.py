"""Fixtures of the integration tests: the real node processes, an rclpy probe node on the
system's own domain, and helpers to wait on the running system."""

import os
import time

import pytest

os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
os.environ.setdefault('FASTDDS_BUILTIN_TRANSPORTS', 'UDPv4')


@pytest.fixture
def make_system(tmp_path):
    """Factory for started :class:`eha_bringup.bringup.System` objects, all stopped at the end."""
    from eha_bringup.bringup import System
    started = []

    def make(*args, **kwargs):
        kwargs.setdefault('log_dir', tmp_path / f'logs{len(started)}')
        sysm = System(*args, **kwargs).start()
        started.append(sysm)
        return sysm

    yield make
    for sysm in started:
        sysm.stop()


@pytest.fixture
def probe():
    """Factory: an rclpy node in its own context on a given domain (shut down at the end)."""
    import rclpy
    made = []

    def make(domain_id):
        ctx = rclpy.Context()
        rclpy.init(context=ctx, domain_id=domain_id)
        node = rclpy.create_node('test_probe', context=ctx)
        made.append((ctx, node))
        return node

    yield make
    for ctx, node in made:
        node.destroy_node()
        ctx.try_shutdown()


def _spin_until(node, cond, timeout):
    """Spin ``node`` until ``cond()`` holds; False on timeout."""
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    ex = SingleThreadedExecutor(context=node.context)
    ex.add_node(node)
    try:
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            if cond():
                return True
            ex.spin_once(timeout_sec=0.05)
        return cond()
    finally:
        ex.remove_node(node)
        ex.shutdown(timeout_sec=0.0)
        assert rclpy  # imported for the side effect of loading the bindings


def _call(node, client, request, timeout=10.0):
    assert client.wait_for_service(timeout_sec=timeout), f'{client.srv_name} not available'
    fut = client.call_async(request)
    assert _spin_until(node, fut.done, timeout), f'{client.srv_name} did not answer'
    return fut.result()


@pytest.fixture
def spin_until():
    """spin_until(node, cond, timeout): spin until cond() holds; False on timeout."""
    return _spin_until


@pytest.fixture
def call():
    """call(node, client, request): a service call, answered within the timeout."""
    return _call


def run_system(controller, trajectory, case, *, bag_path, duration, layout='composed',
               mode='lockstep', plant_overrides=None, overrides=None, log_dir=None,
               during=None, timeout=300.0):
    """Drive a :class:`eha_bringup.bringup.System` as ``run_scenario`` does (start, wait for
    the plant, stop in order, keep params.yaml, check the bag), with plant-only overrides.

    ``during(sysm, state)`` is called about every 0.1 s while the plant runs (``state['t']``:
    the plant's last reported sim time). Returns (System, {process: exit code}); every
    process it started is stopped before it returns or raises.
    """
    import re

    from eha_bringup.bringup import System
    progress = re.compile(r'(?:progress|run complete): t = ([0-9.]+) s')
    state = {'t': 0.0}

    def on_line(line):
        m = progress.search(line)
        if m:
            state['t'] = float(m.group(1))

    sysm = System(controller, trajectory, case, mode=mode, layout=layout, duration=duration,
                  bag_path=bag_path, overrides=overrides, plant_overrides=plant_overrides,
                  log_dir=log_dir, on_plant_line=on_line)
    plant_code = None
    try:
        sysm.start()
        plant = sysm.procs['plant']
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            plant_code = plant.wait(0.1)
            if plant_code is not None or sysm.failed_early() is not None:
                break
            if during is not None:
                during(sysm, state)
    finally:
        codes = sysm.stop(plant_code)
    sysm.write_params()
    return sysm, codes
