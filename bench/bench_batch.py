"""Wall time of one eha sweep batch per scheduler and worker count (batch.map_runs).

python bench/bench_batch.py [--small N] [--large N] [--duration S] [--schedulers pool local]
                            [--workers 1 2] [--scheduler-address tcp://H:P]

Each line: scheduler, workers, runs, wall time (the whole batch, cluster start included),
the wall time of a second batch on the same, started cluster (``warm``), the CPU time of this
process and its worker processes for both batches, then the machine's load. The results
of every configuration are checked equal to the first.
"""

import argparse
import os
import resource
import time

from eha_bringup.commands.sweep import sweep

from eha_bringup import batch


def _cpu():
    own = resource.getrusage(resource.RUSAGE_SELF)
    kids = resource.getrusage(resource.RUSAGE_CHILDREN)
    return own.ru_utime + own.ru_stime + kids.ru_utime + kids.ru_stime


def one(scheduler, workers, runs, duration):
    """(wall s including start, wall s of a second batch on the same cluster, CPU s of this
    process and its (ended) worker processes for both batches, results)."""
    c0 = _cpu()
    t0 = time.monotonic()
    with batch.session(scheduler, workers, progress=False):
        res = sweep(['dbc'], ['vfs'], ['case1'], runs, 0, 'realistic', duration,
                    workers=workers)
        t1 = time.monotonic()
        res2 = sweep(['dbc'], ['vfs'], ['case1'], runs, 0, 'realistic', duration,
                     workers=workers)
        t2 = time.monotonic()
    assert res == res2
    return t1 - t0, t2 - t1, _cpu() - c0, res


def main():
    p = argparse.ArgumentParser()
    p.add_argument('--small', type=int, default=8)
    p.add_argument('--large', type=int, default=100)
    p.add_argument('--duration', type=float, default=10.0)
    p.add_argument('--schedulers', nargs='+', default=['pool', 'local'])
    p.add_argument('--workers', nargs='+', type=int, default=[1, 2])
    p.add_argument('--scheduler-address', default=None,
                   help='also an existing cluster (its own worker count)')
    a = p.parse_args()
    print(f'load before: {os.getloadavg()}')
    configs = [(s, w) for s in a.schedulers for w in a.workers]
    if a.scheduler_address:
        configs.append((a.scheduler_address, 0))
    ref = {}
    for runs in (a.small, a.large):
        for s, w in configs:
            first, warm, cpu, res = one(s, w, runs, a.duration)
            if runs in ref:
                assert res == ref[runs], f'{s} x{w}: results differ'
            ref.setdefault(runs, res)
            print(f'{s:>8} workers {w}  {runs:4d} runs x {a.duration:g} s: {first:7.2f} s '
                  f'(warm {warm:6.2f} s)  CPU both {cpu:7.2f} s  '
                  f'load {os.getloadavg()[0]:.2f}', flush=True)
    print(f'load after: {os.getloadavg()}')


if __name__ == '__main__':
    main()
