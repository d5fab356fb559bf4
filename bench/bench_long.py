"""Long runs: record N s of sim time, then score the bag; memory and time of both.

    python bench/bench_long.py                       # 600 s, lockstep, composed, then score
    python bench/bench_long.py --duration 120 --mode realtime --layout processes
    python bench/bench_long.py --score-only bags/NAME
    python bench/bench_long.py --all                 # 600 s in each layout x mode, recorded

Prints the run's wall time, the bag's size, the wall time and peak RSS of ``eha score``, the
RSS of every process of the run (sampled once a second from /proc) at 60 s of sim time and
at the end, their growth per simulated minute after the warm-up (from 60 s on, least
squares) and the peak of each. Sim time of a sample: the messages on /eha/state in the
bag's metadata.yaml (the recorder refreshes it 4 times a second) x 1 ms (0 until the first
is recorded); without a bag (or in real time, where sim time is wall time) the wall time
since the first RSS sample that saw more than one process of the run (the nodes starting:
"60 s" then includes their start-up).

``--all`` runs the four layout x mode combinations one after another (lockstep composed
first, the only one scored unless ``--score-all``) and ends with one table: per process, its
RSS at 60 s, at the end and the verdict of the flatness criterion.

Done-when figures of issue 24: the scorer <= 300 MB peak RSS and <= 0.03 s wall per sim
second; every process ends within 10 % of its RSS at 60 s.
"""

from __future__ import annotations

import argparse
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import yaml

sys.path.insert(0, str(Path(__file__).resolve().parent))
import machine  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent
EHA = str(ROOT / 'eha')
PAGE = os.sysconf('SC_PAGE_SIZE')


def _children():
    """{pid: [child pids]} of every process (from /proc/*/stat)."""
    out = {}
    for d in Path('/proc').iterdir():
        if not d.name.isdigit():
            continue
        try:
            stat = (d / 'stat').read_text()
        except OSError:
            continue
        ppid = int(stat[stat.rindex(')') + 2:].split()[1])
        out.setdefault(ppid, []).append(int(d.name))
    return out


def tree(pid):
    """pid and all its descendants."""
    kids, todo, seen = _children(), [pid], []
    while todo:
        p = todo.pop()
        seen.append(p)
        todo += kids.get(p, [])
    return seen


def rss_mb(pid):
    try:
        pages = int(Path(f'/proc/{pid}/statm').read_text().split()[1])
    except (OSError, ValueError, IndexError):
        return None
    return pages * PAGE / 1e6


def name_of(pid):
    """A short name: the ROS executable or node, else the command."""
    try:
        argv = Path(f'/proc/{pid}/cmdline').read_bytes().split(b'\0')
    except OSError:
        return None
    argv = [a.decode(errors='replace') for a in argv if a]
    if not argv:
        return None
    for a in argv:
        if a.startswith('__node:='):
            return a.split(':=', 1)[1]
    if os.path.basename(argv[0]).startswith('python') and len(argv) > 1:
        if argv[1] in ('-m', '-c') and len(argv) > 2:       # python -m module / -c code
            what = argv[2] if argv[1] == '-m' else argv[2].strip().splitlines()[0][:24]
            return f'python {argv[1]} {what}'
        base = os.path.basename(argv[1])
        if base.endswith('_node') or base in ('eha_system', 'eha'):
            argv = argv[1:]
        else:
            return f'python {base}'
    for a in argv:
        base = os.path.basename(a)
        if base.endswith('_node') or base in ('eha_system', 'eha'):
            return base + (f' {argv[argv.index(a) + 1]}' if base == 'eha'
                           and argv.index(a) + 1 < len(argv) else '')
    return os.path.basename(argv[0])


def sim_time(bag):
    try:
        doc = yaml.safe_load((bag / 'metadata.yaml').read_text())
        for t in doc['rosbag2_bagfile_information']['topics_with_message_count']:
            if t['topic_metadata']['name'] == '/eha/state':
                return t['message_count'] * 1e-3
    except (OSError, yaml.YAMLError, KeyError, TypeError):
        return None
    return None


def run(args, bags_dir):
    name = f'long_{args.mode}_{args.layout}_{int(args.duration)}s'
    cmd = [EHA, 'run', '--controller', 'proposed', '--trajectory', 'vfs', '--case', 'case1',
           '--mode', args.mode, '--layout', args.layout, '--duration', str(args.duration),
           '--quiet', '--bags-dir', str(bags_dir), '--bag', name]
    if args.no_record:
        cmd.append('--no-record')
    bag = bags_dir / name
    t0 = time.monotonic()
    # the run's output to a file: a pipe read only at the end would fill (real time warns)
    # and stop the run on its next write
    log = tempfile.TemporaryFile(mode='w+')
    proc = subprocess.Popen(cmd, stdout=log, stderr=subprocess.STDOUT, text=True)
    samples = []            # (sim s, {(pid, name): MB})
    first = None
    while proc.poll() is None:
        now = time.monotonic()
        by_bag = not args.no_record and args.mode == 'lockstep'
        sim = sim_time(bag) if by_bag else None
        if by_bag and sim is None:
            sim = 0.0               # starting: no sample recorded yet
        rows = {}
        for pid in tree(proc.pid):
            nm, mb = name_of(pid), rss_mb(pid)
            if nm and mb and nm not in ('bash', 'setup.sh', 'env', 'sleep'):
                rows[(pid, nm)] = mb
        if rows and len(rows) > 1:
            if first is None:
                first = now
            samples.append((sim if sim is not None else now - first, rows))
        time.sleep(1.0)
    log.seek(0)
    out = log.read()
    log.close()
    wall = time.monotonic() - t0
    if proc.returncode != 0:            # said why (e.g. samples lost in real time)
        lines = [ln for ln in out.splitlines() if 'error' in ln.lower()]
        print(f'eha run exited with {proc.returncode}: ' + (lines[-1] if lines else out[-500:]))
    return bag, wall, samples


def report_rss(samples, duration, label=''):
    names = {}
    for _sim, rows in samples:
        for key in rows:
            names.setdefault(key, None)
    print(f'RSS of the run\'s processes [MB] ({len(samples)} samples, 1/s):')
    print(f'  {"process":34s} {"at 60 s":>8s} {"end":>8s} {"peak":>8s} {"end/60s":>8s} '
          f'{"MB/sim min":>10s}')
    worst = 0.0
    verdicts = []
    for key in names:
        series = [(s, rows[key]) for s, rows in samples if key in rows]
        if len(series) < 3:
            continue
        at60 = next((mb for s, mb in series if s >= min(60.0, 0.5 * duration)), series[0][1])
        end = series[-1][1]
        peak = max(mb for _, mb in series)
        tail = [(s, mb) for s, mb in series if s >= min(60.0, 0.5 * duration)]
        slope = 0.0
        if len(tail) >= 3:
            ms = sum(s for s, _ in tail) / len(tail)
            mm = sum(mb for _, mb in tail) / len(tail)
            den = sum((s - ms) ** 2 for s, _ in tail)
            slope = 60.0 * sum((s - ms) * (mb - mm) for s, mb in tail) / den if den else 0.0
        worst = max(worst, end / at60 - 1)
        print(f'  {key[1][:34]:34s} {at60:8.1f} {end:8.1f} {peak:8.1f} {end / at60:8.3f} '
              f'{slope:10.3f}')
        verdicts.append((label, key[1], at60, end, peak, slope))
    print(f'largest end / (RSS at 60 s) - 1 over the processes: {100 * worst:.1f} % '
          '(target <= 10 %)', flush=True)
    return verdicts


def score(bag, sim):
    t0 = time.monotonic()
    with tempfile.TemporaryFile() as out, tempfile.TemporaryFile() as err:
        proc = subprocess.Popen([EHA, 'score', '--json', str(bag)], stdout=out, stderr=err)
        # ru_maxrss of wait4: this child and its waited-for descendants only (kB)
        _pid, status, usage = os.wait4(proc.pid, 0)
        wall = time.monotonic() - t0
        peak = usage.ru_maxrss / 1e3
        cpu = usage.ru_utime + usage.ru_stime
        if os.waitstatus_to_exitcode(status) != 0:
            err.seek(0)
            raise SystemExit(f'eha score failed: {err.read().decode()[-500:]}')
    per = (f', {wall / sim:.4f} s wall and {cpu / sim:.4f} s CPU per sim second (target '
           f'<= 0.03 s wall)') if sim else ''
    print(f'eha score: {wall:.2f} s wall, {cpu:.2f} s CPU (user + sys), peak RSS {peak:.0f} MB '
          f'(target <= 300){per}')
    return wall, peak


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--duration', type=float, default=600.0, help='sim seconds (600)')
    ap.add_argument('--mode', default='lockstep', choices=('lockstep', 'realtime'))
    ap.add_argument('--layout', default='composed', choices=('composed', 'processes'))
    ap.add_argument('--no-record', action='store_true', help='run without a recorder')
    ap.add_argument('--no-score', action='store_true', help='do not score the bag')
    ap.add_argument('--keep', metavar='DIR', help='keep the bag in DIR (default: deleted)')
    ap.add_argument('--score-only', metavar='BAG', help='only score this bag')
    ap.add_argument('--all', action='store_true',
                    help='each layout x mode in turn (recorded), then one verdict table')
    ap.add_argument('--score-all', action='store_true',
                    help='with --all: score every bag (default: the lockstep composed one)')
    args = ap.parse_args()
    machine.print_state()
    if args.all:
        return run_all(args)
    if args.score_only:
        bag = Path(args.score_only)
        sim = sim_time(bag)
        print(f'bag {bag}: {_size(bag) / 1e6:.0f} MB, {sim} s of sim time')
        score(bag, sim)
        machine.print_load()
        return
    one(args)
    machine.print_load()


def run_all(args):
    """Every layout x mode (lockstep composed first), then the verdict of each process."""
    verdicts = []
    for layout, mode in (('composed', 'lockstep'), ('composed', 'realtime'),
                         ('processes', 'realtime'), ('processes', 'lockstep')):
        sub = argparse.Namespace(**{**vars(args), 'layout': layout, 'mode': mode,
                                    'no_score': args.no_score or not (
                                        args.score_all or (layout, mode) ==
                                        ('composed', 'lockstep'))})
        print(f'\n== {layout} / {mode}, {args.duration:g} s', flush=True)
        machine.print_state('before')
        verdicts += one(sub, f'{layout}/{mode}')
        machine.print_load()
    print(f'\nRSS flatness over {args.duration:g} s (criterion: end within 10 % of the RSS at '
          f'60 s):')
    print(f'  {"layout/mode":20s} {"process":34s} {"at 60 s":>8s} {"end":>8s} {"end/60s":>8s} '
          f'{"MB/sim min":>10s} verdict')
    for label, name, at60, end, _peak, slope in verdicts:
        ok = abs(end / at60 - 1) <= 0.10
        print(f'  {label:20s} {name[:34]:34s} {at60:8.1f} {end:8.1f} {end / at60:8.3f} '
              f'{slope:10.3f} {"ok" if ok else "GROWS"}')


def one(args, label=''):
    """One run (and its score): prints its figures; -> report_rss's verdict rows."""
    tmp = Path(args.keep) if args.keep else Path(tempfile.mkdtemp(prefix='eha_long_'))
    tmp.mkdir(parents=True, exist_ok=True)
    try:
        bag, wall, samples = run(args, tmp)
        print(f'eha run --mode {args.mode} --layout {args.layout} --duration {args.duration:g}'
              f'{" --no-record" if args.no_record else ""}: {wall:.1f} s wall '
              f'({args.duration / wall:.2f}x real time, tool start included)')
        if not args.no_record:
            print(f'bag: {_size(bag) / 1e6:.0f} MB ({_size(bag) / 1e6 / args.duration * 60:.1f}'
                  f' MB per sim minute)')
        verdicts = report_rss(samples, args.duration, label)
        if not args.no_record and not args.no_score:
            score(bag, args.duration)
    finally:
        if not args.keep:
            shutil.rmtree(tmp, ignore_errors=True)
    return verdicts


def _size(bag):
    return sum(f.stat().st_size for f in Path(bag).iterdir() if f.is_file())


if __name__ == '__main__':
    main()
