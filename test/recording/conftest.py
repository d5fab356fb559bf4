"""Fixtures of the recording tests: an own ROS domain per test process, process cleanup,
synthetic bags with known signals."""

import os
import signal
import subprocess
import sys
from pathlib import Path

import pytest

# Own DDS domain for this test process (isolated from concurrent runs), localhost only.
os.environ['ROS_DOMAIN_ID'] = str(os.getpid() % 100 + 100)
os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
os.environ.setdefault('FASTDDS_BUILTIN_TRANSPORTS', 'UDPv4')
os.environ.setdefault('MPLBACKEND', 'Agg')

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))


class Procs:
    """Processes a test starts; each in its own process group, all ended at teardown."""

    def __init__(self):
        self.procs = []

    def start(self, cmd, **kwargs):
        kwargs.setdefault('stdout', subprocess.PIPE)
        kwargs.setdefault('stderr', subprocess.PIPE)
        kwargs.setdefault('text', True)
        proc = subprocess.Popen(cmd, start_new_session=True, **kwargs)
        self.procs.append(proc)
        return proc

    def cleanup(self):
        for proc in self.procs:
            if proc.poll() is None:
                try:
                    os.killpg(proc.pid, signal.SIGKILL)
                except ProcessLookupError:
                    pass
            try:
                proc.communicate(timeout=10)
            except (subprocess.TimeoutExpired, ValueError):
                pass


@pytest.fixture
def procs():
    p = Procs()
    yield p
    p.cleanup()


def eha(*args, timeout=120, **kwargs):
    """Run the eha tool in a subprocess."""
    return subprocess.run([sys.executable, '-m', 'eha_bringup.cli', *map(str, args)],
                          capture_output=True, text=True, timeout=timeout, **kwargs)
