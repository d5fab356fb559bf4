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

import argparse
import contextlib
import sys
from collections.abc import Callable, Iterable, Iterator
from typing import TYPE_CHECKING, Any, Protocol, TypeVar

from eha_bringup.commands import UsageError

# multiprocessing and tqdm are imported where they are used: a command that maps no batch (a
# single eha sim) does not load them (0.01-0.03 s of its start)
if TYPE_CHECKING:
    from multiprocessing.pool import Pool as PoolType

Job = TypeVar('Job')
Result = TypeVar('Result')


class Bar(Protocol):
    """What map_runs needs of a progress bar (tqdm's or :class:`_NoBar`)."""

    def update(self, n: int = 1) -> Any: ...

#: the scheduler of a command that does not say (measured in docs/scale.md: the pool starts
#: in 0.1 s, a LocalCluster in ~3 s plus each worker's engine load, and is no faster
#: per run on one machine)
DEFAULT_SCHEDULER = 'pool'


class _Session:
    def __init__(self, scheduler: str = DEFAULT_SCHEDULER, workers: int = 2,
                 progress: bool | None = None) -> None:
        if scheduler not in ('pool', 'local') and not str(scheduler).startswith(
                ('tcp://', 'tls://', 'inproc://', 'ucx://')):
            raise ValueError(f'--scheduler {scheduler!r}: not pool, local nor an address '
                             'like tcp://HOST:PORT')
        self.scheduler = scheduler
        self.workers = workers
        self.progress = progress
        self._client: Any = None        # distributed.Client (optional heavy dependency)
        self._cluster: Any = None
        self._pool: PoolType | None = None

    def pool(self) -> 'PoolType':
        """The session's process pool (pool scheduler, workers > 1; started on first use and
        kept for every later map, so each worker loads the jitted engine once)."""
        if self._pool is None:
            from multiprocessing import Pool  # local: see the imports
            self._pool = Pool(self.workers)
        return self._pool

    def client(self) -> Any:
        """The Dask client (started on first use; None for the pool)."""
        if self.scheduler == 'pool':
            return None
        if self._client is None:
            from distributed import Client, LocalCluster  # local: heavy (distributed, ~0.9 s)
            if self.scheduler == 'local':
                self._cluster = LocalCluster(n_workers=max(1, self.workers),
                                             threads_per_worker=1, processes=True,
                                             dashboard_address=None, silence_logs=40)
                self._client = Client(self._cluster)
            else:
                try:
                    self._client = Client(self.scheduler, timeout=10)
                except OSError as exc:
                    raise UsageError(f'--scheduler {self.scheduler}: cannot connect '
                                     f'({exc})') from None
        return self._client

    def close(self) -> None:
        if self._pool is not None:
            self._pool.close()
            self._pool.join()
            self._pool = None
        if self._client is not None:
            self._client.close()
        if self._cluster is not None:
            self._cluster.close()
        self._client = self._cluster = None


_current: _Session | None = None


def session(scheduler: str = DEFAULT_SCHEDULER, workers: int = 2,
            progress: bool | None = None) -> contextlib.AbstractContextManager[_Session]:
    """Every map_runs inside uses ``scheduler`` (``pool``, ``local`` or a Dask scheduler's
    address) with ``workers`` local processes (pool, local), and shows a progress bar when
    ``progress`` is true (None: when stderr is a terminal). A bad ``scheduler`` raises
    ValueError here, before anything runs."""
    return _scope(_Session(scheduler, workers, progress))


@contextlib.contextmanager
def _scope(new: _Session) -> Iterator[_Session]:
    global _current
    outer, _current = _current, new
    try:
        yield new
    finally:
        new.close()
        _current = outer


def current_client() -> Any:
    """The Dask client of the open session, or None (no session, or the pool)."""
    return _current.client() if _current is not None else None


def add_arguments(p: argparse.ArgumentParser, workers: int = 2) -> None:
    """The batch options of every command that runs batches (sweep, tolerance, detect, tune,
    report): --workers, --scheduler, --quiet."""
    p.add_argument('--workers', type=int, default=workers,
                   help=f'local worker processes (pool, local; default {workers})')
    p.add_argument('--scheduler', default=DEFAULT_SCHEDULER, metavar='pool|local|tcp://H:P',
                   help='where the runs go: pool (default, a local process pool), local (a '
                        'Dask LocalCluster of --workers processes) or the address of a '
                        'running Dask scheduler (docs/scale.md)')
    p.add_argument('--quiet', action='store_true', help='no progress bar')


def session_of(args: argparse.Namespace) -> contextlib.AbstractContextManager[_Session]:
    """The session the options of add_arguments ask for."""
    if args.workers < 1:
        raise ValueError('--workers must be >= 1')
    return session(args.scheduler, args.workers, False if args.quiet else None)


def progress_bar(total: int, desc: str = 'runs',
                 enabled: bool | None = None) -> contextlib.AbstractContextManager[Bar]:
    """A tqdm bar on stderr (runs done / left), or a no-op when ``enabled`` is false or
    (None) stderr is not a terminal."""
    if enabled is None:
        enabled = sys.stderr.isatty()
    if not enabled or total < 2:
        return contextlib.nullcontext(_NoBar())
    from tqdm import tqdm  # local: see the imports
    bar: contextlib.AbstractContextManager[Bar] = tqdm(
        total=total, desc=desc, unit='run', file=sys.stderr, leave=False, dynamic_ncols=True)
    return bar


class _NoBar:
    def update(self, n: int = 1) -> None:
        pass


def _chunk(fn: Callable[[Job], Result], jobs: Iterable[Job]) -> list[Result]:
    return [fn(j) for j in jobs]


def map_runs(fn: Callable[[Job], Result], jobs: Iterable[Job], workers: int = 2,
             chunksize: int | None = 1, desc: str = 'runs') -> list[Result]:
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
            out: list[Result] = []
            for j in jobs:
                out.append(fn(j))
                bar.update(1)
            return out
        if chunksize is None:    # the pool's own choice, as Pool.map makes it
            chunksize, extra = divmod(len(jobs), min(workers, len(jobs)) * 4)
            chunksize += bool(extra)
        if s is not None:
            return _imap(s.pool(), fn, jobs, chunksize, bar)
        from multiprocessing import Pool  # local: see the imports
        with Pool(min(workers, len(jobs))) as pool:
            return _imap(pool, fn, jobs, chunksize, bar)


def _imap(pool: 'PoolType', fn: Callable[[Job], Result], jobs: list[Job], chunksize: int,
          bar: Bar) -> list[Result]:
    out: list[Result] = []
    for r in pool.imap(fn, jobs, chunksize=chunksize):
        out.append(r)
        bar.update(1)
    return out


def _map_dask(client: Any, fn: Callable[[Job], Result], jobs: list[Job], chunksize: int,
              desc: str, progress: bool | None) -> list[Result]:
    from distributed import as_completed  # local: heavy (distributed, ~0.9 s)
    chunks = [jobs[i:i + chunksize] for i in range(0, len(jobs), chunksize)]
    futures = client.map(_chunk, [fn] * len(chunks), chunks, pure=False)
    index = {f.key: i for i, f in enumerate(futures)}
    results: list[list[Result]] = [[] for _ in chunks]
    try:
        with progress_bar(len(jobs), desc, progress) as bar:
            for fut in as_completed(futures):
                results[index[fut.key]] = fut.result()
                bar.update(len(chunks[index[fut.key]]))
    except BaseException:
        client.cancel(futures)
        raise
    return [r for chunk in results for r in chunk]
