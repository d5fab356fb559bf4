"""Helpers of the integration tests (imported by name: pytest puts this directory on
sys.path)."""

import contextlib
import subprocess
import time

#: lockstep.max_speed while a test's service calls are under way (conftest's ``pace``): a
#: second of sim time takes 50 s of wall time, far beyond every call's timeout
CRAWL = 0.02


def run_system(controller, trajectory, case, *, bag_path, duration, layout='composed',
               mode='lockstep', plant_overrides=None, overrides=None, log_dir=None,
               during=None, timeout=300.0, spool=True):
    """Drive a :class:`eha_bringup.bringup.System` as ``run_scenario`` does (start, wait for
    the plant, stop in order, keep params.yaml, check the bag), with plant-only overrides.

    ``during(sysm, state)`` is called about every 0.1 s while the plant runs (``state['t']``:
    the plant's last reported sim time, from its status). Returns (System, {process: exit
    code}); every process it started is stopped before it returns or raises.
    """
    from eha_bringup.bringup import System

    from eha_common import status as node_status
    state = {'t': 0.0}

    def on_status(status):
        if status.node == 'plant' and status.event in (node_status.PROGRESS,
                                                       node_status.COMPLETE):
            state['t'] = float(status.values['t'])

    sysm = System(controller, trajectory, case, mode=mode, layout=layout, duration=duration,
                  bag_path=bag_path, overrides=overrides, plant_overrides=plant_overrides,
                  log_dir=log_dir, on_status=on_status, spool=spool)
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


def exit_report(sysm, codes, n=12):
    """{process: exit code} and the last ``n`` log lines of every process that did not exit
    0, for an assertion message (a failure under load says why, not only that)."""
    procs = {**sysm.procs, 'recorder': sysm.recorder}
    tails = [f'--- {name} (exit {code}):\n{procs[name].tail(n)}'
             for name, code in codes.items() if code != 0 and procs.get(name) is not None]
    return '\n'.join([repr(codes), *tails])


@contextlib.contextmanager
def tmpfs(path, options):
    """A tmpfs mounted on the existing directory ``path`` with mount ``options`` (e.g.
    'size=300k', 'ro,size=64k'); the test is skipped where mounting is not permitted."""
    import pytest
    r = subprocess.run(['mount', '-t', 'tmpfs', '-o', options, 'tmpfs', str(path)],
                       capture_output=True, text=True)
    if r.returncode != 0:
        pytest.skip(f'cannot mount a tmpfs here ({r.stderr.strip() or r.returncode})')
    try:
        yield path
    finally:
        subprocess.run(['umount', '-l', str(path)], capture_output=True)


def finish_and_load(sysm, bag, timeout=120):
    """Wait for the plant's end, stop the system in order (every exit code 0), load the bag."""
    from eha_analysis.bag import load_bag
    plant = sysm.procs['plant']
    assert plant.wait(timeout) == 0, plant.tail()
    codes = sysm.stop(0)
    assert all(c == 0 for c in codes.values()), codes
    return load_bag(bag)
