"""A batch of independent runs: the one map of ``eha sim --table``, ``eha sweep``,
``eha tolerance``, ``eha detect``, ``eha tune`` and ``eha report``, on a local process pool
(the default), a Dask LocalCluster (``--scheduler local``) or an existing Dask cluster
(``--scheduler tcp://HOST:PORT``; docs/scale.md).

A command's ``run`` happens inside :func:`session` (cli.main opens it from the options
:func:`add_arguments` adds), so every ``map_runs`` below it uses the chosen scheduler and one
cluster connection for the whole command. The results are the same, in the same order,
whatever the scheduler: every job is a pure function of its arguments (seeded worlds), and a
job's result is put back at its index.
"""

import contextlib
import sys
from multiprocessing import Pool

#: the scheduler of a command that does not say (measured in docs/scale.md: the pool starts
#: in 0.1 s, a LocalCluster in ~3 s plus each worker's engine load, and is no faster
#: per run on one machine)
DEFAULT_SCHEDULER = 'pool'


class _Session:
    def __init__(self, scheduler=DEFAULT_SCHEDULER, workers=2, progress=None):
        if scheduler not in ('pool', 'local') and not str(scheduler).startswith(
                ('tcp://', 'tls://', 'inproc://', 'ucx://')):
            raise ValueError(f'--scheduler {scheduler!r}: not pool, local nor an address '
                             'like tcp://HOST:PORT')
        self.scheduler = scheduler
        self.workers = workers
        self.progress = progress
        self._client = None
        self._cluster = None
        self._pool = None

    def pool(self):
        """The session's process pool (pool scheduler, workers > 1; started on first use and
        kept for every later map, so each worker loads the jitted engine once)."""
        if self._pool is None:
            self._pool = Pool(self.workers)
        return self._pool

    def client(self):
        """The Dask client (started on first use; None for the pool)."""
        if self.scheduler == 'pool':
            return None
        if self._client is None:
            from distributed import Client, LocalCluster
            if self.scheduler == 'local':
                self._cluster = LocalCluster(n_workers=max(1, self.workers),
                                             threads_per_worker=1, processes=True,
                                             dashboard_address=None, silence_logs=40)
                self._client = Client(self._cluster)
            else:
                try:
                    self._client = Client(self.scheduler, timeout=10)
                except OSError as exc:
                    from eha_bringup.commands import UsageError
                    raise UsageError(f'--scheduler {self.scheduler}: cannot connect '
                                     f'({exc})') from None
        return self._client

    def close(self):
        if self._pool is not None:
            self._pool.close()
            self._pool.join()
            self._pool = None
        if self._client is not None:
            self._client.close()
        if self._cluster is not None:
            self._cluster.close()
        self._client = self._cluster = None


_current = None


def session(scheduler=DEFAULT_SCHEDULER, workers=2, progress=None):
    """Every map_runs inside uses ``scheduler`` (``pool``, ``local`` or a Dask scheduler's
    address) with ``workers`` local processes (pool, local), and shows a progress bar when
    ``progress`` is true (None: when stderr is a terminal). A bad ``scheduler`` raises
    ValueError here, before anything runs."""
    return _scope(_Session(scheduler, workers, progress))


@contextlib.contextmanager
def _scope(new):
    global _current
    outer, _current = _current, new
    try:
        yield _current
    finally:
        _current.close()
        _current = outer


def current_client():
    """The Dask client of the open session, or None (no session, or the pool)."""
    return _current.client() if _current is not None else None


def add_arguments(p, workers=2):
    """The batch options of every command that runs batches (sweep, tolerance, detect, tune,
    report): --workers, --scheduler, --quiet."""
    p.add_argument('--workers', type=int, default=workers,
                   help=f'local worker processes (pool, local; default {workers})')
    p.add_argument('--scheduler', default=DEFAULT_SCHEDULER, metavar='pool|local|tcp://H:P',
                   help='where the runs go: pool (default, a local process pool), local (a '
                        'Dask LocalCluster of --workers processes) or the address of a '
                        'running Dask scheduler (docs/scale.md)')
    p.add_argument('--quiet', action='store_true', help='no progress bar')


def session_of(args):
    """The session the options of add_arguments ask for."""
    if args.workers < 1:
        raise ValueError('--workers must be >= 1')
    return session(args.scheduler, args.workers, False if args.quiet else None)


def progress_bar(total, desc='runs', enabled=None):
    """A tqdm bar on stderr (runs done / left), or a no-op when ``enabled`` is false or
    (None) stderr is not a terminal."""
    if enabled is None:
        enabled = sys.stderr.isatty()
    if not enabled or total < 2:
        return contextlib.nullcontext(_NoBar())
    from tqdm import tqdm
    return tqdm(total=total, desc=desc, unit='run', file=sys.stderr, leave=False,
                dynamic_ncols=True)


class _NoBar:
    def update(self, n=1):
        pass


def _chunk(fn, jobs):
    return [fn(j) for j in jobs]


def map_runs(fn, jobs, workers=2, chunksize=1, desc='runs'):
    """[fn(job) for job in jobs], in order: on the open session's Dask cluster, else on
    ``workers`` processes (``chunksize`` None: the pool's own choice), or in this process when
    workers <= 1 or there is at most one job; the results are the same either way."""
    jobs = list(jobs)
    s = _current
    progress = s.progress if s is not None else False
    client = s.client() if s is not None and len(jobs) > 1 else None
    if client is not None:
        return _map_dask(client, fn, jobs, chunksize or 1, desc, progress)
    if s is not None:
        workers = s.workers
    with progress_bar(len(jobs), desc, progress) as bar:
        if workers <= 1 or len(jobs) <= 1:
            out = []
            for j in jobs:
                out.append(fn(j))
                bar.update(1)
            return out
        if chunksize is None:    # the pool's own choice, as Pool.map makes it
            chunksize, extra = divmod(len(jobs), min(workers, len(jobs)) * 4)
            chunksize += bool(extra)
        if s is not None:
            return _imap(s.pool(), fn, jobs, chunksize, bar)
        with Pool(min(workers, len(jobs))) as pool:
            return _imap(pool, fn, jobs, chunksize, bar)


def _imap(pool, fn, jobs, chunksize, bar):
    out = []
    for r in pool.imap(fn, jobs, chunksize=chunksize):
        out.append(r)
        bar.update(1)
    return out


def _map_dask(client, fn, jobs, chunksize, desc, progress):
    from distributed import as_completed
    chunks = [jobs[i:i + chunksize] for i in range(0, len(jobs), chunksize)]
    futures = client.map(_chunk, [fn] * len(chunks), chunks, pure=False)
    index = {f.key: i for i, f in enumerate(futures)}
    results = [None] * len(chunks)
    try:
        with progress_bar(len(jobs), desc, progress) as bar:
            for fut in as_completed(futures):
                results[index[fut.key]] = fut.result()
                bar.update(len(chunks[index[fut.key]]))
    except BaseException:
        client.cancel(futures)
        raise
    return [r for chunk in results for r in chunk]
