"""Micro-benchmark of one delivery (issue #3): prints numbers, asserts nothing.

A ping-pong of raw JointState messages (the payload of one /eha/observer/sigma1 sample,
``encode_vector(SIGMA1, 0.0, (1.0,))``), reliable keep-last 100, taken with the lean wait set
(:class:`eha_common.hot_loop.HotLoop` spinning with ``until=``), ``--n`` round trips per
setting after a warm-up (discovery and matching are not timed):

  (a) two processes, Fast DDS's default publication mode;
  (b) two processes, RMW_FASTRTPS_PUBLICATION_MODE=SYNCHRONOUS;
  (c) two processes, synchronous, transient-local instead of volatile;
  (g) as (b), both processes SCHED_BATCH and pinned to one CPU;
  (h) as (b), SCHED_BATCH, each process pinned to a CPU of its own (what the processes
      layout does in lockstep, eha_bringup.scheduling, for a delivery between its halves);
  (i), (j) as (g), (h), with what ``eha run`` sets (eha_bringup.system.dds_environment:
      synchronous publication and the project's Fast DDS profile, config/fastdds.xml);
  (d) two nodes in one process (one context), synchronous;
  (e) the same, RMW_FASTRTPS_PUBLICATION_MODE=ASYNCHRONOUS;
  (d') as (d), spun by rclpy.experimental.EventsExecutor (spin_until_future_complete)
       instead of HotLoop;
  (f) as (d), delivered in-process (eha_common.intra: the composed layout's path; the
      samples still go to DDS when a reader in another process is matched, none here);
  (p) the operating system's floor, no ROS: two processes exchanging one byte over a pair of
      pipes, SCHED_BATCH, both pinned to one CPU (the placement of (g));
  (q) the same, pinned to one CPU each (the placement of (h)): the cost of waking a process
      on the other CPU, which every delivery between the processes layout's halves pays.

Per setting: wall time per round trip (the pinger's perf_counter over the n round trips) and
CPU per round trip of each process (time.process_time over the same window; the echo's from
its first timed message to the stop message). Each setting runs in its own child processes,
on its own ROS_DOMAIN_ID (random, 150-230), ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST; the
children are killed at the end whatever happened.

Run: ./eha --help >/dev/null && source tools/env.sh && python bench/bench_delivery.py [--n N]
"""

import argparse
import json
import os
import random
import subprocess
import sys
import time

from children import reap, result_of
from machine import print_load, print_state

PING, PONG = '/bench/ping', '/bench/pong'
WARMUP = 500
RESEND = 0.05          # warm-up: resend a ping not answered within this [s]

SETTINGS = (
    # key, description, processes, publication mode (None: default; 'eha': what eha run
    # sets, eha_bringup.system.dds_environment), durability, executor, placement (None: the
    # OS's; 'one': both processes SCHED_BATCH on one CPU; 'two': each SCHED_BATCH on a CPU
    # of its own: eha_bringup.scheduling)
    ('a', 'two processes, default publication', 2, None, 'volatile', 'hotloop', None),
    ('b', 'two processes, synchronous', 2, 'SYNCHRONOUS', 'volatile', 'hotloop', None),
    ('c', 'two processes, synchronous, transient-local', 2, 'SYNCHRONOUS', 'transient_local',
     'hotloop', None),
    ('g', 'two processes, synchronous, SCHED_BATCH, both pinned to one CPU', 2, 'SYNCHRONOUS',
     'volatile', 'hotloop', 'one'),
    ('h', 'two processes, synchronous, SCHED_BATCH, pinned to one CPU each', 2,
     'SYNCHRONOUS', 'volatile', 'hotloop', 'two'),
    ('i', 'as (g), with the Fast DDS profile of eha run', 2, 'eha', 'volatile', 'hotloop',
     'one'),
    ('j', 'as (h), with the Fast DDS profile of eha run', 2, 'eha', 'volatile', 'hotloop',
     'two'),
    ('d', 'one process (two nodes), synchronous', 1, 'SYNCHRONOUS', 'volatile', 'hotloop',
     None),
    ('e', 'one process (two nodes), asynchronous', 1, 'ASYNCHRONOUS', 'volatile', 'hotloop',
     None),
    ("d'", 'one process (two nodes), synchronous, EventsExecutor', 1, 'SYNCHRONOUS',
     'volatile', 'events', None),
    ('f', 'one process (two nodes), in-process delivery (eha_common.intra, the composed '
     'layout)', 1, 'SYNCHRONOUS', 'volatile', 'intra', None),
    ('p', 'no ROS: two processes, a pipe, SCHED_BATCH, both pinned to one CPU', 2, None,
     'volatile', 'pipe', 'one'),
    ('q', 'no ROS: two processes, a pipe, SCHED_BATCH, pinned to one CPU each', 2, None,
     'volatile', 'pipe', 'two'),
)


# ------------------------------------------------------------------------------ children

def payloads():
    from eha_common import topics as T
    measured = T.encode_vector(T.SIGMA1, 0.0, (1.0,))
    stop = T.encode_vector(T.SIGMA1, 1.0e6, (0.0,))
    return measured, stop, lambda seq: T.encode_vector(T.SIGMA1, 1.0 + seq, (1.0,))


def profile(durability):
    from eha_common.qos import reliable
    from rclpy.qos import DurabilityPolicy
    return reliable(100, DurabilityPolicy.TRANSIENT_LOCAL if durability == 'transient_local'
                    else DurabilityPolicy.VOLATILE)


class Pinger:
    """Warm-up (sequenced pings, resent until answered), then n timed round trips of the
    fixed payload, then one stop message."""

    def __init__(self, node, qos, n):
        from sensor_msgs.msg import JointState
        self.measured, self.stop, self.warm = payloads()
        self.n = n
        self.pub = node.create_publisher(JointState, PING, qos)
        self.sub = node.create_subscription(JointState, PONG, self.on_pong, qos, raw=True)
        self.seq = 0
        self.expect = None
        self.sent_at = 0.0
        self.count = 0
        self.timed = False
        self.done = False
        self.result = {}
        self.on_done = None

    def start(self):
        self._send_warm()

    def _send_warm(self):
        self.expect = self.warm(self.seq)
        self.sent_at = time.monotonic()
        self.pub.publish(self.expect)

    def resend_due(self):
        return None if self.timed or self.done else self.sent_at + RESEND

    def resend(self):
        if not self.timed and not self.done:
            self._send_warm()

    def on_pong(self, data):
        if self.timed:
            if data != self.measured:
                return            # a late warm-up duplicate
            self.count += 1
            if self.count < self.n:
                self.pub.publish(self.measured)
                return
            wall = time.perf_counter() - self.w0
            cpu = time.process_time() - self.c0
            self.pub.publish(self.stop)
            self.result = {'n': self.n, 'wall': wall, 'cpu': cpu}
            self.done = True
            if self.on_done:
                self.on_done()
            return
        if data != self.expect:
            return                # a duplicate (resent) warm-up ping's answer
        self.seq += 1
        if self.seq < WARMUP:
            self._send_warm()
            return
        self.timed = True
        self.w0 = time.perf_counter()
        self.c0 = time.process_time()
        self.pub.publish(self.measured)


class Echo:
    def __init__(self, node, qos):
        from sensor_msgs.msg import JointState
        self.measured, self.stop, _ = payloads()
        self.pub = node.create_publisher(JointState, PONG, qos)
        self.sub = node.create_subscription(JointState, PING, self.on_ping, qos, raw=True)
        self.c0 = None
        self.count = 0
        self.done = False
        self.result = {}

    def on_ping(self, data):
        if data == self.stop:
            cpu = time.process_time() - self.c0 if self.c0 is not None else float('nan')
            self.result = {'n': self.count, 'cpu': cpu}
            self.done = True
            return
        if data == self.measured:
            if self.c0 is None:
                self.c0 = time.process_time()
            self.count += 1
        self.pub.publish(data)


def _intra_round_trips(qos, n):
    """(f): ping-pong between two nodes through eha_common.intra, spun by HotLoop."""
    import rclpy
    from eha_common.hot_loop import HotLoop
    from eha_common.intra import IntraProcess, Writer, subscribe
    from sensor_msgs.msg import JointState

    from eha_common import topics as T
    pnode = rclpy.create_node('bench_ping')
    enode = rclpy.create_node('bench_echo')

    # the topics of two real one-value samples (the DDS topics PING/PONG carry the same
    # payload in the other settings)
    ping_t, pong_t = T.SIGMA1, T.SIGMA2
    bus = IntraProcess([ping_t, pong_t])
    ping = Writer(pnode.create_publisher(JointState, ping_t, qos), ping_t, None, bus,
                  'bench_ping')
    echo = Writer(enode.create_publisher(JointState, pong_t, qos), pong_t, None, bus,
                  'bench_echo')
    st = {'i': 0, 'done': False}

    def on_pong(_ns, _values):
        st['i'] += 1
        if st['i'] == WARMUP:
            st['t0'], st['c0'] = time.perf_counter(), time.process_time()
        if st['i'] >= WARMUP + n:
            st['wall'] = time.perf_counter() - st['t0']
            st['cpu'] = time.process_time() - st['c0']
            st['done'] = True
            return
        ping.publish(st['i'] * 1e-3, (1.0,))
    subscribe(enode, bus, JointState, ping_t, None, lambda ns, v: echo.publish(ns * 1e-9, v),
              qos)
    subscribe(pnode, bus, JointState, pong_t, None, on_pong, qos)
    ping.publish(0.0, (1.0,))
    HotLoop([pnode, enode], [], intra=bus).spin(until=lambda: st['done'])
    return {'n': n, 'wall': st['wall'], 'cpu': st['cpu'], 'echo_n': n}


def _pipe_child(role, n, fds):
    """(p), (q): one byte over a pair of pipes; warm-up b'w', timed b'x', stop b'q'."""
    rd, wr = (int(f) for f in fds.split(','))
    out = {'role': role}
    if role == 'echo':
        c0, count = None, 0
        while True:
            b = os.read(rd, 1)
            if b in (b'q', b''):
                break
            if b == b'x':
                if c0 is None:
                    c0 = time.process_time()
                count += 1
            os.write(wr, b)
        out.update(n=count, cpu=time.process_time() - c0 if c0 is not None else float('nan'))
    else:
        for _ in range(WARMUP):
            os.write(wr, b'w')
            os.read(rd, 1)
        w0, c0 = time.perf_counter(), time.process_time()
        for _ in range(n):
            os.write(wr, b'x')
            os.read(rd, 1)
        out.update(n=n, wall=time.perf_counter() - w0, cpu=time.process_time() - c0)
        os.write(wr, b'q')
    print('RESULT ' + json.dumps(out), flush=True)
    return 0


def child(role, durability, n, executor):
    import rclpy
    from eha_common.hot_loop import HotLoop
    rclpy.init()
    qos = profile(durability)
    out = {'role': role}
    try:
        if role == 'echo':
            node = rclpy.create_node('bench_echo')
            echo = Echo(node, qos)
            HotLoop([node], [echo.sub]).spin(until=lambda: echo.done)
            out.update(echo.result)
        elif role == 'ping':
            node = rclpy.create_node('bench_ping')
            ping = Pinger(node, qos, n)
            ping.start()
            HotLoop([node], [ping.sub], timers=[(ping.resend_due, ping.resend)]).spin(
                until=lambda: ping.done)
            out.update(ping.result)
        elif executor == 'intra':
            out.update(_intra_round_trips(qos, n))
        else:   # 'local': both nodes in this process, one context
            pnode = rclpy.create_node('bench_ping')
            enode = rclpy.create_node('bench_echo')
            echo = Echo(enode, qos)
            ping = Pinger(pnode, qos, n)
            if executor == 'events':
                from rclpy.experimental import EventsExecutor
                from rclpy.task import Future
                ex = EventsExecutor()
                ex.add_node(pnode)
                ex.add_node(enode)
                future = Future()
                ping.on_done = lambda: future.set_result(True)
                pnode.create_timer(RESEND, ping.resend)
                ping.start()
                ex.spin_until_future_complete(future, timeout_sec=300.0)
                # the stop message: let the echo take it (not timed)
                t_end = time.monotonic() + 5.0
                while not echo.done and time.monotonic() < t_end:
                    ex.spin_once(timeout_sec=0.1)
                ex.shutdown()
            else:
                ping.start()
                HotLoop([pnode, enode], [ping.sub, echo.sub],
                        timers=[(ping.resend_due, ping.resend)]).spin(
                    until=lambda: ping.done and echo.done)
            out.update(ping.result)
            out['echo_n'] = echo.result.get('n')
    finally:
        print('RESULT ' + json.dumps(out), flush=True)
        try:
            rclpy.shutdown()
        except Exception:  # noqa: BLE001
            pass
    return 0


# ------------------------------------------------------------------------------ parent

def placement(kind, role):
    """The eha_bringup.scheduling.Sched of one process of a setting (None: the OS's)."""
    from eha_bringup.scheduling import Sched
    cpus = sorted(os.sched_getaffinity(0))
    if kind is None or len(cpus) < 2:
        return None
    return Sched(batch=True, cpus=(cpus[0],) if kind == 'one' or role == 'echo'
                 else (cpus[1],))


def run_setting(setting, n, domain, timeout):
    key, desc, nproc, mode, durability, executor, kind = setting
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain), ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST')
    env.pop('ROS_LOCALHOST_ONLY', None)
    env.pop('RMW_FASTRTPS_PUBLICATION_MODE', None)
    env.pop('FASTRTPS_DEFAULT_PROFILES_FILE', None)
    if mode == 'eha':
        from eha_bringup.system import dds_environment
        env.update(dds_environment())
    elif mode:
        env['RMW_FASTRTPS_PUBLICATION_MODE'] = mode
    base = [sys.executable, os.path.abspath(__file__), '--child', '--durability', durability,
            '--n', str(n), '--executor', executor]
    roles = ['echo', 'ping'] if nproc == 2 else ['local']
    procs = {}
    texts = {}
    # (p), (q): ping -> echo and echo -> ping pipes, each child keeps its two ends
    pipes = (os.pipe(), os.pipe()) if executor == 'pipe' else None
    fds = {'ping': (pipes[1][0], pipes[0][1]), 'echo': (pipes[0][0], pipes[1][1])} \
        if pipes else {}
    try:
        try:
            for role in roles:
                sched = placement(kind, role)
                extra = ['--fds', ','.join(map(str, fds[role]))] if role in fds else []
                procs[role] = subprocess.Popen(base + ['--role', role] + extra, env=env,
                                               text=True, stdout=subprocess.PIPE,
                                               stderr=subprocess.STDOUT,
                                               pass_fds=fds.get(role, ()),
                                               preexec_fn=sched.apply if sched else None)
        finally:   # the children hold their ends now (or did not start): close ours
            for end in (e for pair in (pipes or ()) for e in pair):
                os.close(end)
        main = 'ping' if nproc == 2 else 'local'
        texts[main] = procs[main].communicate(timeout=timeout)[0]
        if nproc == 2:
            texts['echo'] = procs['echo'].communicate(timeout=10)[0]
    except subprocess.TimeoutExpired:
        pass
    finally:
        reap(procs, texts)
    res = {role: result_of(texts.get(role)) for role in procs}
    codes = {role: p.returncode for role, p in procs.items()}
    tails = {role: '\n'.join((texts.get(role) or '').splitlines()[-10:]) for role in procs}
    return res, codes, tails


def main():
    ap = argparse.ArgumentParser(description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument('--n', type=int, default=5000, help='timed round trips per setting')
    ap.add_argument('--timeout', type=float, default=180.0, help='per setting [s]')
    ap.add_argument('--only', default='', help="comma-separated setting keys, e.g. a,d,d'")
    ap.add_argument('--child', action='store_true', help=argparse.SUPPRESS)
    ap.add_argument('--role', default='local', help=argparse.SUPPRESS)
    ap.add_argument('--durability', default='volatile', help=argparse.SUPPRESS)
    ap.add_argument('--executor', default='hotloop', help=argparse.SUPPRESS)
    ap.add_argument('--fds', default='', help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.child and args.executor == 'pipe':
        return _pipe_child(args.role, args.n, args.fds)
    if args.child:
        return child(args.role, args.durability, args.n, args.executor)

    print_state(extra=os.environ.get('RMW_IMPLEMENTATION') or '')
    print(f'{args.n} timed round trips per setting after {WARMUP} warm-up ones; raw JointState '
          f'sigma1 payload, reliable keep-last 100', flush=True)
    keys = {k.strip() for k in args.only.split(',') if k.strip()}
    domains = random.sample(range(150, 231), len(SETTINGS))
    rows = []
    for setting, domain in zip(SETTINGS, domains, strict=True):
        if keys and setting[0] not in keys:
            continue
        key, desc = setting[0], setting[1]
        res, codes, tails = run_setting(setting, args.n, domain, args.timeout)
        main_res = res.get('ping') or res.get('local') or {}
        ok = 'wall' in main_res and all(c == 0 for c in codes.values())
        if ok:
            n = main_res['n']
            rt = main_res['wall'] / n * 1e6
            cpu_p = main_res['cpu'] / n * 1e6
            echo = res.get('echo') or {}
            cpu_e = echo.get('cpu', float('nan')) / n * 1e6 if setting[2] == 2 else None
            rows.append((key, desc, rt, cpu_p, cpu_e, 'ok'))
            cpus = (f'CPU/round trip pinger {cpu_p:.1f} us, echo {cpu_e:.1f} us' if cpu_e
                    is not None else f'CPU/round trip (the one process) {cpu_p:.1f} us')
            print(f'({key}) {desc} [domain {domain}]: {rt:.1f} us/round trip, {cpus}',
                  flush=True)
        else:
            rows.append((key, desc, float('nan'), float('nan'), None, f'failed {codes}'))
            print(f'({key}) {desc} [domain {domain}]: FAILED, exit codes {codes}')
            for role, t in tails.items():
                print(f'  --- {role} (last lines)\n{t}')
    print_load()
    print()
    print('| setting | round trip [us] | CPU/round trip, pinger (or the process) [us] | '
          'CPU/round trip, echo [us] | |')
    print('|---|---:|---:|---:|---|')
    for key, desc, rt, cpu_p, cpu_e, st in rows:
        echo = '-' if cpu_e is None else f'{cpu_e:.1f}'
        print(f'| ({key}) {desc} | {rt:.1f} | {cpu_p:.1f} | {echo} | {st} |')
    return 0


if __name__ == '__main__':
    sys.exit(main())
