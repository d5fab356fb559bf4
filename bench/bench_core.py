"""Wall time of the numerical core: one plant step, one 30 s scenario, the full table.

    source tools/env.sh && python bench/bench_core.py [--no-table]
"""

import argparse
import time

from eha_bringup.commands.sim import format_tables, run_table
from eha_bringup.engine import run_in_process
from eha_bringup.scenarios import get_scenario
from eha_controller.gains import ControllerGains
from eha_plant.disturbance import LumpedDisturbance
from eha_plant.plant import JIT, EHAPlant


def main():
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument('--no-table', action='store_true')
    args = ap.parse_args()
    plant = EHAPlant(disturbance=LumpedDisturbance())
    plant.step(0.0, 1e-3)  # compile / load the cached kernel
    n = 5000
    t0 = time.perf_counter()
    for _ in range(n):
        plant.step(0.01, 1e-3)
    print(f'plant step (50 RK4 substeps, jit={JIT}): {(time.perf_counter() - t0) / n * 1e6:.1f} us')
    for controller in ('proposed', 'bsmcdo', 'dbc'):
        t0 = time.perf_counter()
        run_in_process(controller, get_scenario('vfs', 'case2'))
        print(f'one 30 s scenario ({controller}, vfs, case2): {time.perf_counter() - t0:.2f} s')
    if not args.no_table:
        t0 = time.perf_counter()
        results = run_table(ControllerGains(), None, workers=2)
        print(f'full table (18 runs, Pool of 2): {time.perf_counter() - t0:.2f} s')
        print(format_tables(results))


if __name__ == '__main__':
    main()
