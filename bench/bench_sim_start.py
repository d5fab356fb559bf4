"""Wall and CPU time of one ``eha sim`` command, process start included (issue 21: one 30 s
scenario at >= 30x real time, i.e. <= 1.0 s wall, warm: the numba cache already filled).

    python bench/bench_sim_start.py [--repeat N] [--eha PATH] [-- sim arguments]

Runs ``<eha> sim --controller proposed --trajectory vfs --case case1`` (or the arguments
after ``--``) once to fill the caches, then N times (default 7), and prints each run's wall
time (``time.perf_counter`` around it) and CPU time (user + sys of the command and its
children, ``getrusage(RUSAGE_CHILDREN)``), their min and median, the load average before and
after, and the CPU model. ``--eha`` runs another checkout's front door (before/after
comparisons: alternate the two). On a shared machine the CPU time is the steadier figure.
"""

import argparse
import os
import platform
import resource
import statistics
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
DEFAULT = ('sim', '--controller', 'proposed', '--trajectory', 'vfs', '--case', 'case1')


def cpu_model() -> str:
    try:
        for line in Path('/proc/cpuinfo').read_text().splitlines():
            if line.startswith('model name'):
                return line.split(':', 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or 'unknown'


def one_run(cmd: list[str]) -> tuple[float, float]:
    """(wall, CPU) seconds of one run of ``cmd`` (its output discarded; exit 0 required)."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL)
    wall = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return wall, cpu


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument('--repeat', type=int, default=7)
    ap.add_argument('--eha', default=str(ROOT / 'eha'), help='the front door to run')
    ap.add_argument('args', nargs='*', help='the eha arguments (default: %(default)s)',
                    default=list(DEFAULT))
    args = ap.parse_args()
    cmd = [args.eha, *args.args]
    print(' '.join(cmd))
    print(f'CPU: {cpu_model()}, {os.cpu_count()} logical CPUs')
    one_run(cmd)                    # warm: numba's cache, the .pyc, the page cache
    load0 = os.getloadavg()
    walls, cpus = [], []
    for _ in range(max(1, args.repeat)):
        wall, cpu = one_run(cmd)
        walls.append(wall)
        cpus.append(cpu)
        print(f'  wall {wall:.3f} s  CPU {cpu:.3f} s')
    load1 = os.getloadavg()
    print(f'wall min {min(walls):.3f} s, median {statistics.median(walls):.3f} s; '
          f'CPU min {min(cpus):.3f} s, median {statistics.median(cpus):.3f} s '
          f'({len(walls)} runs)')
    print(f'load average before {load0[0]:.2f} {load0[1]:.2f} {load0[2]:.2f}, '
          f'after {load1[0]:.2f} {load1[1]:.2f} {load1[2]:.2f}')
    sys.stdout.flush()


if __name__ == '__main__':
    main()
