"""Benchmark of the distributed system (issue #3): prints numbers, asserts nothing.

One run, one machine, one scenario (proposed, vfs, case1; 30 s of sim time per run by
default), the matrix layout (composed, processes) x mode (lockstep, realtime) x recorder
(off, on):
- lockstep: steps per second, speed versus real time, total wall time of the run (start-up
  and shutdown included);
- realtime at 1 kHz: fraction of periods on time, period jitter p50/p99, state-to-command
  latency p50/p99, late and missed commands, watchdog trips;
- both: samples kept in the bag (recorder on; of the plant's steps, per sampled topic, the
  worst one) and the processes' exit codes.
The timing numbers come from the plant's closing ``timing:`` log line (the same statistics it
publishes on /diagnostics): ``plant.log`` in the processes layout, ``system.log`` in the
composed one. The machine state (nproc, load average, CPU model) is printed first, a
markdown table for the README last.

Each process is scheduled as ``eha run`` does (``--sched auto``, eha_bringup.scheduling:
SCHED_FIFO in real time, SCHED_BATCH and pinned to one half of the CPUs in lockstep with the
processes layout); ``--sched normal`` measures the same rows with the OS defaults.

Run: ./eha --help >/dev/null && source tools/env.sh && python bench/bench_nodes.py
     [--duration S] [--only layout=composed] [--only mode=realtime,recorder=on]
     [--sched normal] [--no-limits]

After the rows (the whole matrix; ``--limits`` with ``--only``), the same run prints the
limits beside them: the one-delivery micro-benchmark (bench_delivery.py, the settings of the
README) and the processes layout's no-work skeleton (bench_skeleton.py).
"""

import argparse
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from eha_analysis.bag import message_counts, missing_samples
from eha_bringup.bringup import PROCESS_SPECS, SYSTEM, run_scenario
from machine import print_state

from eha_bringup import layouts, scheduling

LAYOUTS = ('composed', 'processes')
MODES = ('lockstep', 'realtime')
RECORDERS = ('off', 'on')


def timing(outcome, layout):
    log = Path(outcome.log_dir) / ('system.log' if layout == 'composed' else 'plant.log')
    try:
        lines = log.read_text(errors='replace').splitlines()
    except OSError:
        return {}
    for line in reversed(lines):
        if 'timing: ' in line:
            return dict(kv.split('=', 1) for kv in line.split('timing: ', 1)[1].split()
                        if '=' in kv)
    return {}


def cpu_use(outcome):
    """{process: (process CPU [s], main thread CPU [s], RSS at the end [MB])} from the
    ``cpu:`` line each process logs when it stops spinning (eha_common.sampled_node)."""
    out = {}
    for p in sorted(Path(outcome.log_dir).glob('*.log')):
        try:
            lines = p.read_text(errors='replace').splitlines()
        except OSError:
            continue
        for line in lines:
            if '] cpu: ' not in line:
                continue
            name = line.split(']', 1)[0].lstrip('[')
            kv = dict(x.split('=', 1) for x in line.split('cpu: ', 1)[1].split() if '=' in x)
            try:
                out[name] = (float(kv['process']), float(kv['main_thread']),
                             float(kv['rss_mb']))
            except (KeyError, ValueError):
                pass
    return out


def log_tail(outcome, n=15):
    out = []
    for p in sorted(Path(outcome.log_dir).glob('*.log')):
        try:
            lines = p.read_text(errors='replace').splitlines()[-n:]
        except OSError:
            continue
        out.append(f'--- {p.name} (last {len(lines)} lines)')
        out.extend(lines)
    return '\n'.join(out)


def num(tm, key):
    try:
        return float(tm[key])
    except (KeyError, ValueError):
        return float('nan')


def parse_only(specs):
    """--only 'layout=composed,mode=realtime' (repeatable) -> {key: set of values}."""
    keep = {}
    for spec in specs or ():
        for item in spec.split(','):
            key, _, value = item.partition('=')
            key = key.strip()
            if key not in ('layout', 'mode', 'recorder'):
                raise SystemExit(f'--only: unknown key {key!r} (layout, mode, recorder)')
            keep.setdefault(key, set()).add(value.strip())
    return keep


def bag_kept(outcome, steps):
    """(kept, steps, worst topic, counts) or None without a bag."""
    if outcome.bag_path is None:
        return None
    try:
        missing = missing_samples(outcome.bag_path, steps)
        counts = message_counts(outcome.bag_path)
    except Exception as exc:  # noqa: BLE001 - a benchmark reports, it does not fail
        return ('error', steps, f'{type(exc).__name__}: {exc}', {})
    worst = max(missing, key=missing.get) if missing else ''
    return (steps - missing.get(worst, 0), steps, worst, counts)


def fmt(x, spec='.0f'):
    return 'n/a' if x != x else format(x, spec)   # NaN -> n/a


def describe_sched(mode, layout, rec, sched):
    """How each process of the row is scheduled (what the bringup's System applies), one
    line."""
    plan = scheduling.plan(mode, layout, PROCESS_SPECS, sched,
                           spool=layout == 'processes' and rec == 'on')
    groups = {}
    for _package, _exe, name, _args in layouts.processes(layout, rec == 'on'):
        name = name or SYSTEM.name
        s = plan.get(name)
        groups.setdefault(s.describe() if s else 'normal', []).append(name)
    return '; '.join(f'{k}: {", ".join(v)}' for k, v in groups.items())


def run_row(layout, mode, rec, duration, out, sched='auto', suffix=''):
    name = f'{layout}_{mode}_rec-{rec}{suffix}'
    print(f'{layout} {mode} recorder {rec}: {describe_sched(mode, layout, rec, sched)}', flush=True)
    o = run_scenario('proposed', 'vfs', 'case1', mode=mode, layout=layout, duration=duration,
                     record=(rec == 'on'), bags_dir=out, bag_name=name, progress=False,
                     sched=sched)
    tm = timing(o, layout)
    steps = int(num(tm, 'steps')) if tm.get('steps') else 0
    cpu = cpu_use(o)
    row = {'layout': layout, 'mode': mode, 'recorder': rec, 'outcome': o, 'timing': tm,
           'steps': steps, 'kept': bag_kept(o, steps) if rec == 'on' else None,
           'cpu_us': sum(c[0] for c in cpu.values()) / steps * 1e6 if steps and cpu
           else float('nan')}
    head = (f'{layout:9s} {mode:8s} recorder {rec:3s} rc={o.returncode} '
            f'exit codes {o.exit_codes}')
    if mode == 'lockstep':
        wall = num(tm, 'wall_time')
        body = (f'{fmt(steps / wall if wall == wall and wall > 0 else float("nan"))} steps/s, '
                f'{fmt(num(tm, "speed_factor"), ".2f")}x real time, '
                f'run wall time {o.wall_time:.1f} s (start-up/shutdown incl.)')
    else:
        body = (f'on time {fmt(num(tm, "on_time_fraction"), ".4f")}, '
                f'jitter p50/p99 {fmt(num(tm, "period_jitter_p50_us"))}/'
                f'{fmt(num(tm, "period_jitter_p99_us"))} us, '
                f'latency p50/p99 {fmt(num(tm, "latency_p50_us"))}/'
                f'{fmt(num(tm, "latency_p99_us"))} us, late {tm.get("late_commands", "n/a")}, '
                f'missed {tm.get("missed_commands", "n/a")}, '
                f'watchdog trips {tm.get("watchdog_trips", "n/a")}, '
                f'run wall time {o.wall_time:.1f} s')
    kept = row['kept']
    if kept is not None:
        body += f', bag kept {kept[0]}/{kept[1]} samples'
        if kept[0] != kept[1]:
            body += f' (worst topic {kept[2]})'
    print(f'{head}: {body}', flush=True)
    if cpu and steps:
        # CPU per step of every process (from its start of spinning, so the wait for the
        # start barrier is included): what the load of other processes distorts least
        print(f'  CPU per step {row["cpu_us"]:.0f} us, all processes; ' + ', '.join(
            f'{n} {c[0] / steps * 1e6:.0f} (main thread {c[1] / steps * 1e6:.0f})'
            for n, c in cpu.items()) + '; RSS at the end ' + ', '.join(
            f'{n} {c[2]:.0f} MB' for n, c in cpu.items()), flush=True)
    if o.returncode:
        msg = '\n'.join((o.message or '').splitlines()[:15])
        print(f'  FAILED: {msg}\n  log dir {o.log_dir}\n{log_tail(o)}', flush=True)
    if not tm:
        print(f'  (no timing: line in the plant log; log dir {o.log_dir})', flush=True)
    return row


def table(rows, duration, machine):
    lines = [f'proposed / vfs / case1, {duration:g} s of sim time per run; nproc '
             f'{machine["nproc"]}, load average at start {machine["load"][0]:.2f}, '
             f'{machine["cpu"]}', '',
             '| layout | mode | recorder | steps/s | speed | run wall [s] | on time | '
             'jitter p50/p99 [us] | latency p50/p99 [us] | late | missed | watchdog | '
             'bag kept | CPU per step [us] | exit |',
             '|---|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---|']
    for r in rows:
        tm, o = r['timing'], r['outcome']
        wall = num(tm, 'wall_time')
        if r['mode'] == 'lockstep':
            sps = fmt(r['steps'] / wall) if wall == wall and wall > 0 else 'n/a'
            speed = f'{fmt(num(tm, "speed_factor"), ".2f")}x'
            rt = ['', '', '', '', '', '']
        else:
            sps, speed = '', ''
            rt = [fmt(num(tm, 'on_time_fraction'), '.4f'),
                  f'{fmt(num(tm, "period_jitter_p50_us"))} / '
                  f'{fmt(num(tm, "period_jitter_p99_us"))}',
                  f'{fmt(num(tm, "latency_p50_us"))} / {fmt(num(tm, "latency_p99_us"))}',
                  tm.get('late_commands', 'n/a'), tm.get('missed_commands', 'n/a'),
                  tm.get('watchdog_trips', 'n/a')]
        kept = r['kept']
        kept_s = '-' if kept is None else f'{kept[0]} / {kept[1]}'
        bad = ' '.join(f'{k}={v}' for k, v in o.exit_codes.items() if v != 0)
        why = bad or ((o.message or '').splitlines() or [''])[0][:90]
        exit_s = 'ok' if o.returncode == 0 else f'rc={o.returncode} ({why})'
        lines.append(f'| {r["layout"]} | {r["mode"]} | {r["recorder"]} | {sps} | {speed} | '
                     f'{o.wall_time:.1f} | ' + ' | '.join(str(x) for x in rt) +
                     f' | {kept_s} | {fmt(r["cpu_us"])} | {exit_s} |')
    return '\n'.join(lines)


def main():
    ap = argparse.ArgumentParser(description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument('--duration', type=float, default=30.0, help='sim time per run [s]')
    ap.add_argument('--only', action='append', metavar='KEY=VALUE[,KEY=VALUE]',
                    help='keep only these rows (layout, mode, recorder; repeatable)')
    ap.add_argument('--repeat', type=int, default=1,
                    help='run each row this many times (the table gives every run)')
    ap.add_argument('--sched', choices=scheduling.CHOICES, default='auto',
                    help='scheduling of the processes (as eha run --sched; default auto)')
    ap.add_argument('--executor', choices=('hot', 'events'),
                    help='how each process spins its nodes (EHA_EXECUTOR; default: hot)')
    ap.add_argument('--limits', action=argparse.BooleanOptionalAction, default=None,
                    help='after the rows, in the same run: the one-delivery micro-benchmark '
                         '(bench_delivery.py) and the processes layout\'s no-work skeleton '
                         '(bench_skeleton.py), so that the limit is visible beside the rows '
                         '(default: on for the whole matrix, off with --only)')
    args = ap.parse_args()
    if args.executor:
        os.environ['EHA_EXECUTOR'] = args.executor
    keep = parse_only(args.only)
    out = tempfile.mkdtemp(prefix='eha-bench-')
    machine = print_state('machine')
    print(f'proposed vfs case1, {args.duration:g} s of sim time per run, executor '
          f'{os.environ.get("EHA_EXECUTOR", "hot")}, scheduling {args.sched} (bags in {out})',
          flush=True)
    rows = []
    t0 = time.monotonic()
    for layout in LAYOUTS:
        for mode in MODES:
            for rec in RECORDERS:
                sel = {'layout': layout, 'mode': mode, 'recorder': rec}
                if any(sel[k] not in v for k, v in keep.items()):
                    continue
                for i in range(max(1, args.repeat)):
                    rows.append(run_row(layout, mode, rec, args.duration, out, args.sched,
                                        suffix=f'-{i}' if args.repeat > 1 else ''))
    print_state(f'machine at the end ({time.monotonic() - t0:.0f} s)')
    print()
    print(table(rows, args.duration, machine))
    if args.limits if args.limits is not None else not keep:
        limits()


#: the limits printed after the rows: (script, arguments)
LIMITS = (('bench_delivery.py', ['--only', 'b,g,h,i,j,d,f,q', '--n', '2000']),
          ('bench_skeleton.py', ['--recorder', 'both', '--steps', '15000']))


def limits():
    """Run the limit benchmarks one after the other and print their output."""
    here = Path(__file__).resolve().parent
    for script, extra in LIMITS:
        print(f'\n# python bench/{script} {" ".join(extra)}', flush=True)
        subprocess.run([sys.executable, str(here / script), *extra], check=False)


if __name__ == '__main__':
    main()
