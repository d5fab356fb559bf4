"""batch.map_runs: the same results, in the same order, on the pool, in this process, on a
Dask LocalCluster and on a Dask cluster of separate processes (``dask scheduler`` and two
``dask worker``, on loopback); the batch options and the progress bar."""

import os
import shutil
import signal
import socket
import subprocess
import sys
import time

import pytest

from eha_bringup import batch, cli


def _square(x):
    return (x, x * x, os.getpid())


def _results(out):
    return [r[:2] for r in out]


def test_every_scheduler_gives_the_same_results_in_order():
    jobs = list(range(7))
    want = [(x, x * x) for x in jobs]
    assert _results(batch.map_runs(_square, jobs, workers=1)) == want
    assert _results(batch.map_runs(_square, jobs, workers=2, chunksize=None)) == want
    with batch.session('pool', workers=2):
        assert _results(batch.map_runs(_square, jobs, chunksize=3)) == want
    with batch.session('local', workers=2) as s:
        out = batch.map_runs(_square, jobs, chunksize=2)
        assert _results(out) == want
        assert os.getpid() not in {r[2] for r in out}      # ran on the cluster's workers
        assert s.client() is batch.current_client()
    assert batch.current_client() is None                  # closed with the session


def test_bad_scheduler_and_workers_are_one_line_errors(capsys):
    assert cli.main(['sweep', '--runs', '1', '--scheduler', 'nowhere']) == 2
    err = capsys.readouterr().err
    assert err.count('\n') == 1 and 'nowhere' in err
    assert cli.main(['sweep', '--runs', '1', '--workers', '0']) == 2
    assert capsys.readouterr().err.count('\n') == 1
    port = _free_port()     # nothing listens there
    rc = cli.main(['sweep', '--controllers', 'dbc', '--trajectories', 'vfs', '--cases',
                   'case1', '--runs', '2', '--duration', '0.05',
                   '--scheduler', f'tcp://127.0.0.1:{port}'])
    err = capsys.readouterr().err
    assert rc == 2 and 'cannot connect' in err and err.count('\n') == 1


def test_progress_bar_is_off_without_a_terminal(capsys):
    with batch.session('pool', workers=1):
        batch.map_runs(_square, range(3))
    assert capsys.readouterr().err == ''
    with batch.session('pool', workers=1, progress=True):
        batch.map_runs(_square, range(3))
    err = capsys.readouterr().err
    assert '0/3' in err and 'run' in err     # runs done / total


def _free_port():
    with socket.socket() as s:
        s.bind(('127.0.0.1', 0))
        return s.getsockname()[1]


def _dask_cli():
    exe = shutil.which('dask') or os.path.join(os.path.dirname(sys.executable), 'dask')
    if not os.path.exists(exe):
        pytest.skip('no dask command-line tool')
    return exe


@pytest.fixture
def two_worker_cluster(tmp_path):
    """A Dask scheduler and two workers, each its own process (group), on loopback ports of
    their own; killed by PID at the end whatever happens."""
    dask = _dask_cli()
    port = _free_port()
    address = f'tcp://127.0.0.1:{port}'
    procs = []

    def start(*argv, name):
        log = open(tmp_path / f'{name}.log', 'w')
        procs.append(subprocess.Popen([dask, *argv], stdout=log, stderr=subprocess.STDOUT,
                                      start_new_session=True, env=dict(os.environ)))
    try:
        start('scheduler', '--host', '127.0.0.1', '--port', str(port), '--no-dashboard',
              name='scheduler')
        for i in range(2):
            start('worker', address, '--host', '127.0.0.1', '--nworkers', '1',
                  '--nthreads', '1', '--no-dashboard', '--name', f'w{i}', name=f'worker{i}')
        from distributed import Client
        deadline = time.monotonic() + 120
        while True:
            try:
                client = Client(address, timeout=5)
                break
            except OSError:
                if time.monotonic() > deadline or procs[0].poll() is not None:
                    raise
                time.sleep(0.5)
        try:
            client.wait_for_workers(2, timeout=120)
            yield address, client
        finally:
            client.close()
    finally:
        for p in reversed(procs):
            if p.poll() is None:
                os.killpg(p.pid, signal.SIGTERM)
        for p in procs:
            try:
                p.wait(timeout=20)
            except subprocess.TimeoutExpired:
                os.killpg(p.pid, signal.SIGKILL)
                p.wait()


def test_sweep_on_a_two_worker_cluster_equals_the_local_run_byte_for_byte(
        two_worker_cluster, tmp_path, capsys):
    address, client = two_worker_cluster
    argv = ['sweep', '--controllers', 'dbc', 'pidff', '--trajectories', 'vfs', '--cases',
            'case1', 'case2', '--runs', '3', '--duration', '0.3', '--quiet']
    assert cli.main([*argv, '--out', str(tmp_path / 'local'), '--workers', '1']) == 0
    assert cli.main([*argv, '--out', str(tmp_path / 'dask'), '--scheduler', address]) == 0
    capsys.readouterr()
    local = (tmp_path / 'local' / 'sweep_runs.csv').read_bytes()
    assert local.count(b'\n') == 1 + 2 * 2 * 3
    assert (tmp_path / 'dask' / 'sweep_runs.csv').read_bytes() == local
    # both workers ran some of the 12 runs
    done = client.run(lambda dask_worker: dask_worker.state.executed_count)
    assert len(done) == 2 and all(n > 0 for n in done.values())
