"""The delivery ceiling of the processes layout in lockstep (issue #8): prints numbers,
asserts nothing.

The same processes, topics, QoS, readers and scheduling as ``eha run --layout processes``
in lockstep (derived from the block table, eha_common.blocks, and eha_bringup.scheduling:
SCHED_BATCH, pinned by ``cpu_group``; synchronous publication; the same lean wait set,
eha_common.hot_loop.HotLoop), but every block does no work at all: it counts what arrives
and, when its step is complete by the data-flow rule (the state of step k and every other
input of step k-1), publishes one fixed, pre-encoded sample per output. No decoding, tag
check, step matching, core, encoding or bag writing (``--work codec`` adds exactly one
piece of the real work: every block decodes and checks the signature of each sample it takes,
and encodes and signs each one it publishes, with eha_common.topics; the recorder verifies
each sample). The plant publishes its state and truth
at step 0 and again on every command (and /clock every ``clock_divider`` samples); the
recorder (``--recorder on``) drains its readers in batches every ``drain_period`` and
acknowledges its step, and the plant stays within ``RECORDER_WINDOW`` steps of it, as the real
ones do. What this skeleton reaches is what the topology and its deliveries allow on this
machine before any of the system's own work: the real system cannot be faster.

Per row (recorder off/on x work none/codec): speed versus real time (``--steps`` steps at
Ts = 1 ms over the plant's wall time from step 0 to the last command) and CPU per step of
every process over the same window (time.process_time, all its threads: Fast DDS's
included), and in total.

Run: ./eha --help >/dev/null && source tools/env.sh && python bench/bench_skeleton.py
     [--steps N] [--recorder off|on|both] [--work none|codec|both] [--repeat R]
"""

import argparse
import json
import os
import random
import subprocess
import sys
import time

from children import reap, result_of
from eha_common.params import COMMON_PARAMS
from machine import print_load, print_state

#: the control period Ts [s] of a run with the default parameters (the stamps are k Ts)
TS = next(p.default for p in COMMON_PARAMS if p.name == 'control_period')
TS_NS = round(TS * 1e9)
START_TIMEOUT = 60.0


# ------------------------------------------------------------------------------ children

def _barrier(pubs, expected):
    """Wait until every publisher has matched its expected readers (the start barrier)."""
    end = time.monotonic() + START_TIMEOUT
    while any(pubs[t].get_subscription_count() < n for t, n in expected.items()):
        if time.monotonic() > end:
            raise RuntimeError(f'start barrier timed out: {expected}')
        time.sleep(0.005)


def child(name, steps, recorder, codec):
    import rclpy
    from eha_common.hot_loop import HotLoop
    from eha_plant.model_params import PLANT_PARAMS
    from rclpy.parameter import Parameter
    from rosgraph_msgs.msg import Clock
    from sensor_msgs.msg import JointState

    from eha_common import blocks, qos
    from eha_common import topics as T

    rclpy.init()
    spec = blocks.RECORDER if name == 'recorder' else blocks.block(name)
    node = rclpy.create_node(spec.name, parameter_overrides=[
        Parameter('use_sim_time', value=spec.sim_time)])
    out = {'name': name}
    st = {'k': 0, 'c0': None, 'w0': None, 'done': False}

    def start_clock():
        st['c0'], st['w0'] = time.process_time(), time.perf_counter()

    def stop_clock():
        out['cpu'] = time.process_time() - st['c0']
        out['wall'] = time.perf_counter() - st['w0']
        st['done'] = True

    key = bytes.fromhex(os.environ['EHA_RUN_KEY']) if codec else None

    def writer(pub, topic):
        """-> publish(k): the sample of step k (pre-encoded, or encoded and signed)."""
        zeros = (0.0,) * len(T.FIELDS[topic])
        if key is None:
            data = T.encode_at(topic, 0, zeros)
            return lambda _k: pub.publish(data)
        enc = T.codec(topic)
        return lambda k: pub.publish(enc.pack(k * TS_NS, zeros, key))

    def check(topic):
        """-> check(data): nothing, or decode and verify as a block does."""
        if key is None:
            return lambda _data: None
        dec = T.codec(topic)
        return lambda data: dec.unpack(data, key)

    timers = []
    if name != 'recorder':          # a block of the chain: its writers and their readers
        profile = qos.CONTROL_QOS
        pubs = {t: node.create_publisher(JointState, t, profile) for t in spec.outputs}
        samples = [writer(pubs[t], t) for t in spec.outputs]
        expected = {t: len(blocks.readers_of(t)) + recorder for t in spec.outputs}
    if name == 'recorder':
        topics = (*T.SAMPLED_TOPICS, T.CLOCK)
        counts = [0] * len(topics)

        def taken_by_executor(i):
            # a message the executor's housekeeping takes counts as well (as the real recorder
            # writes it)
            def on_data(_data):
                counts[i] += 1
            return on_data
        subs = [node.create_subscription(qos.message_type(T.TOPIC_TYPES[t]), t,
                                         taken_by_executor(i), qos.RECORDER_QOS, raw=True)
                for i, t in enumerate(topics)]
        n_sampled = len(T.SAMPLED_TOPICS)
        progress = node.create_publisher(JointState, T.RECORDER_PROGRESS, qos.CONTROL_QOS)
        period = next(p.default for p in spec.param_specs() if p.name == 'drain_period')
        nxt = {'t': time.monotonic(), 'acked': 0}

        def drain():
            nxt['t'] = time.monotonic() + period
            for i, sub in enumerate(subs):
                handle = sub.handle
                while True:
                    with handle:
                        taken = handle.take_message(sub.msg_type, True)
                    if taken is None:
                        break
                    if st['c0'] is None:
                        start_clock()
                    if key is not None:
                        T.verify(topics[i], taken[0], key)
                    counts[i] += 1
            held = min(counts[:n_sampled])
            if held > nxt['acked']:
                nxt['acked'] = held
                progress.publish(T.encode_at(T.RECORDER_PROGRESS, (held - 1) * TS_NS,
                                             (float(held),)))
            if held >= steps and not st['done']:
                stop_clock()
        timers.append((lambda: nxt['t'], drain))
        hot = []
    elif spec is blocks.PLANT:
        command = check(T.COMMAND)
        clock_pub = node.create_publisher(Clock, T.CLOCK, qos.CLOCK_QOS)
        clock_msg = Clock()
        divider = next(p.default for p in PLANT_PARAMS if p.name == 'clock_divider')
        window = {'acked': -1, 'waiting': False}

        def publish_sample():
            if recorder and st['k'] - window['acked'] > qos.RECORDER_WINDOW:
                window['waiting'] = True
                return
            window['waiting'] = False
            if st['k'] % divider == 0:
                clock_pub.publish(clock_msg)
            for publish in samples:
                publish(st['k'])

        def on_command(data):
            command(data)
            st['k'] += 1
            if st['k'] >= steps:
                stop_clock()
                return
            publish_sample()

        def on_progress(data):
            ns, _ = T.decode_vector(T.RECORDER_PROGRESS, data)
            window['acked'] = max(window['acked'], round(ns / TS_NS))
            if window['waiting']:
                publish_sample()
        hot = [node.create_subscription(JointState, T.COMMAND, on_command, profile, raw=True)]
        if recorder:
            hot.append(node.create_subscription(JointState, T.RECORDER_PROGRESS, on_progress,
                                                profile, raw=True))
        _barrier(pubs, expected)
        start_clock()
        publish_sample()
    else:
        counts = {i.topic: 0 for i in spec.inputs}
        lagged = [i.topic for i in spec.inputs if i.lag == 1]

        def release():
            k = st['k']
            while counts[T.STATE] > k and all(counts[t] >= k for t in lagged):
                if st['c0'] is None:
                    _barrier(pubs, expected)
                    start_clock()
                for publish in samples:
                    publish(k)
                k += 1
            st['k'] = k
            if k >= steps and not st['done']:
                stop_clock()

        def reader(topic):
            checked = check(topic)

            def on_data(data):
                checked(data)
                counts[topic] += 1
                release()
            return on_data
        hot = [node.create_subscription(JointState, i.topic, reader(i.topic), profile, raw=True)
               for i in spec.inputs]
    try:
        # a block that is done stays a second for the retransmissions its readers may ask for
        HotLoop([node], hot, timers=timers).spin(
            until=lambda: st['done'] and time.perf_counter() > st['w0'] + out['wall'] + 1.0)
    finally:
        print('RESULT ' + json.dumps(out), flush=True)
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


# ------------------------------------------------------------------------------ parent

def run_once(steps, recorder, codec, domain, timeout):
    """{process: result} of one skeleton run (every process killed at the end)."""
    from eha_bringup import scheduling
    from eha_common import blocks
    specs = list(blocks.BLOCKS) + ([blocks.RECORDER] if recorder else [])
    plan = scheduling.plan('lockstep', 'processes', specs)
    from eha_bringup.system import dds_environment
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain), ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST',
               EHA_RUN_KEY=os.urandom(16).hex())
    for name, value in dds_environment().items():   # as the bringup: yours wins
        env.setdefault(name, value)
    env.pop('ROS_LOCALHOST_ONLY', None)
    procs = {}
    texts = {}
    try:
        for spec in specs:
            sched = plan.get(spec.name)
            procs[spec.name] = subprocess.Popen(
                [sys.executable, os.path.abspath(__file__), '--child', spec.name,
                 '--steps', str(steps), '--recorder', 'on' if recorder else 'off',
                 '--work', 'codec' if codec else 'none'],
                env=env, text=True, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                preexec_fn=sched.apply if sched else None)
        end = time.monotonic() + timeout
        for name, p in procs.items():
            try:
                texts[name] = p.communicate(timeout=max(1.0, end - time.monotonic()))[0]
            except subprocess.TimeoutExpired:
                break
    finally:
        reap(procs, texts)
    results = {}
    for name, text in texts.items():
        results[name] = result_of(text) or {}
        if 'cpu' not in results[name]:
            tail = '\n'.join((text or '').splitlines()[-8:])
            results[name] = {'failed': f'exit {procs[name].returncode}', 'tail': tail}
    return results


def main():
    ap = argparse.ArgumentParser(description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument('--steps', type=int, default=15000, help='steps per run (Ts = 1 ms)')
    ap.add_argument('--recorder', choices=('off', 'on', 'both'), default='both')
    ap.add_argument('--work', choices=('none', 'codec', 'both'), default='none')
    ap.add_argument('--repeat', type=int, default=1, help='runs per row')
    ap.add_argument('--timeout', type=float, default=180.0, help='per run [s]')
    ap.add_argument('--child', default=None, help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.child:
        return child(args.child, args.steps, args.recorder == 'on', args.work == 'codec')

    print_state()
    print(f'skeleton of the processes layout, lockstep, {args.steps} steps per run', flush=True)
    rows = []
    recorders = {'off': (False,), 'on': (True,), 'both': (False, True)}[args.recorder]
    works = {'none': (False,), 'codec': (True,), 'both': (False, True)}[args.work]
    # the rows alternate within each repetition, so that a drift of the machine's speed
    # (common here: up to 2x within an hour) spreads over all of them
    for _ in range(args.repeat):
        for codec in works:
            for recorder in recorders:
                label = (f'recorder {"on" if recorder else "off"}, '
                         f'work {"codec" if codec else "none"}')
                res = run_once(args.steps, recorder, codec, random.randrange(150, 231),
                               args.timeout)
                failed = {n: r for n, r in res.items() if 'failed' in r}
                if failed or 'plant' not in res:
                    print(f'{label}: FAILED')
                    for n, r in failed.items():
                        print(f'  --- {n}: {r["failed"]}\n{r["tail"]}')
                    continue
                speed = args.steps * TS / res['plant']['wall']
                per = {n: r['cpu'] / args.steps * 1e6 for n, r in res.items()}
                total = sum(per.values())
                rows.append((label, speed, total))
                detail = ', '.join(f'{n} {c:.0f}' for n, c in per.items())
                print(f'{label}: {speed:.2f}x real time, CPU per step {total:.0f} us '
                      f'({detail})', flush=True)
    print_load()
    print()
    print('| skeleton row | speed | CPU per step, all processes [us] |')
    print('|---|---:|---:|')
    for label, speed, total in rows:
        print(f'| {label} | {speed:.2f}x | {total:.0f} |')
    return 0


if __name__ == '__main__':
    sys.exit(main())
