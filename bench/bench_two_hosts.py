"""The two-hosts layout against the processes layout with the same subscribing recorder
(``System(spool=False)``, as two-hosts records), 4 s lockstep, proposed / vfs / case2:
the CPU of every node process (RUSAGE_CHILDREN), the wall time and the plant's speed, the
layouts alternating (docs/scale.md section 4). Root only (network namespaces).

    sudo python bench/bench_two_hosts.py [PAIRS]      # after source tools/env.sh
"""
import os
import re
import resource
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / 'test' / 'integration'))
from system_runs import run_system  # noqa: E402


def cpu():
    r = resource.getrusage(resource.RUSAGE_CHILDREN)
    return r.ru_utime + r.ru_stime


def main(pairs):
    for _ in range(pairs):
        for layout in ('two-hosts', 'processes'):
            d = tempfile.mkdtemp(prefix='bench-two-hosts-')
            load = os.getloadavg()[0]
            c0, t0 = cpu(), time.monotonic()
            sysm, codes = run_system('proposed', 'vfs', 'case2', layout=layout, duration=4.0,
                                     bag_path=d + '/bag', log_dir=d + '/logs', spool=False)
            wall, c = time.monotonic() - t0, cpu() - c0
            m = re.search(r'steps in ([0-9.]+) s wall \(([0-9.]+)x',
                          Path(d, 'logs', 'plant.log').read_text())
            ok = all(v == 0 for v in codes.values()) and not sysm.warning
            print(f'{layout:10s} load {load:5.1f} ok {ok} wall {wall:5.1f} s cpu {c:5.1f} s '
                  f'plant {m.group(1) if m else "?"} s {m.group(2) if m else "?"}x', flush=True)


if __name__ == '__main__':
    main(int(sys.argv[1]) if len(sys.argv) > 1 else 3)
