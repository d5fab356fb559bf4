"""Benchmark of the distributed system (issue #3): prints numbers, asserts nothing.

For one scenario (proposed, vfs, case1; 30 s by default), with and without the recorder:
- lockstep: steps per second and speed versus real time;
- realtime at 1 kHz: period jitter p50/p99, state-to-command latency p50/p99, late and
  missed commands, watchdog trips and the fraction of periods on time.
The numbers come from the plant's closing ``timing:`` log line (the same statistics it
publishes on /diagnostics).

Run: ./eha --help >/dev/null && source tools/env.sh && python bench/bench_nodes.py [--duration S]
"""

import argparse
import tempfile

from eha_bringup.bringup import run_scenario

KEYS = ('steps', 'wall_time', 'speed_factor', 'on_time_fraction', 'period_jitter_p50_us',
        'period_jitter_p99_us', 'latency_p50_us', 'latency_p99_us', 'late_commands',
        'missed_commands', 'watchdog_trips')


def timing(outcome):
    for line in reversed((outcome.log_dir / 'plant.log').read_text().splitlines()):
        if 'timing: ' in line:
            return dict(kv.split('=', 1) for kv in line.split('timing: ', 1)[1].split())
    return {}


def main():
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument('--duration', type=float, default=30.0)
    args = ap.parse_args()
    out = tempfile.mkdtemp(prefix='eha-bench-')
    print(f'proposed vfs case1, {args.duration:g} s of sim time per run (bags in {out})')
    for mode in ('lockstep', 'realtime'):
        for record in (False, True):
            o = run_scenario('proposed', 'vfs', 'case1', mode=mode, duration=args.duration,
                             record=record, bags_dir=out, bag_name=f'{mode}_rec{int(record)}',
                             progress=False)
            tm = timing(o)
            head = f'{mode:8s} recorder {"on " if record else "off"} rc={o.returncode}'
            if o.returncode:
                head += f' {o.exit_codes} {o.message.splitlines()[0] if o.message else ""}'
            if mode == 'lockstep':
                steps, wall = float(tm.get('steps', 'nan')), float(tm.get('wall_time', 'nan'))
                print(f'{head}: {steps / wall:.0f} steps/s, {float(tm["speed_factor"]):.2f}x '
                      f'real time (run incl. start-up/shutdown {o.wall_time:.1f} s)')
            else:
                print(f'{head}: ' + ', '.join(f'{k}={tm.get(k)}' for k in KEYS))


if __name__ == '__main__':
    main()
