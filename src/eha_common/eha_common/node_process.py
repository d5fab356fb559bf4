"""A node process: the ``main`` of an executable (:func:`run`: signals, the heap frozen, the
spinning, every node finished, the exit code), the spinning of its nodes (:func:`spin`: the
lean wait set of eha_common.hot_loop, or rclpy's events executor), the spool a node of the
processes layout writes (eha_common.spool), and the CPU line each process logs at the end.
"""

import cProfile
import gc
import os
import signal
import sys
import time
import traceback
from collections.abc import Callable, Iterable, Sequence
from types import FrameType
from typing import Any

import rclpy
from rclpy.clock import Clock, ClockType
from rclpy.executors import ExternalShutdownException
from rclpy.experimental import EventsExecutor
from sensor_msgs.msg import JointState

from eha_common.blocks import BadReference, check_references
from eha_common.hot_loop import HotLoop
from eha_common.intra import Writer
from eha_common.params import ParameterError, Values
from eha_common.spool import SpoolWriter
from eha_common.spool import path_of as spool_path

#: how the nodes of one process are spun: ``hot`` (HotLoop: a lean wait set on the chain's
#: subscriptions; the default) or ``events`` (rclpy's EventsExecutor). In a two-node ping-pong
#: the EventsExecutor is cheaper (bench/bench_delivery.py), but for the whole composed system
#: in lockstep with the recorder it cost more CPU per step than the hot loop, in every pair of
#: runs measured (/tmp harness, 8 s: 3.6-4.6 s CPU against 2.4-3.5 s), so ``hot`` stays.
EXECUTORS = ('hot', 'events')



def spin(nodes: Sequence[Any], until: Callable[[], bool] | None = None,
         executor: str | None = None) -> None:
    """Spin ``nodes`` (one process: one node, or the composed system) until ``until()``
    (default: any node is done). ``executor``: see EXECUTORS (default: $EHA_EXECUTOR, else
    ``hot``)."""
    if until is None:
        def until() -> bool:
            return any(getattr(n, 'done', False) for n in nodes)
    executor = executor or os.environ.get('EHA_EXECUTOR') or 'hot'
    if executor not in EXECUTORS:
        raise ValueError(f'unknown executor {executor!r} (choose from {EXECUTORS})')
    timers = [t for n in nodes for t in n.hot_timers()]
    intra = next((n.intra for n in nodes if getattr(n, 'intra', None) is not None), None)
    if executor == 'hot':
        subs = [s for n in nodes for s in getattr(n, 'hot_subscriptions', ())]
        realtime = any(getattr(n, 'lockstep', True) is False for n in nodes)
        HotLoop(nodes, subs, timers=[(due, fire) for due, fire, _ in timers],
                intra=intra, realtime=realtime).spin(until=until)
        return
    steady = Clock(clock_type=ClockType.STEADY_TIME)
    made = []
    for (due, fire, period), owner in [(t, n) for n in nodes for t in n.hot_timers()]:
        def poll(due: Callable[[], float | None] = due,
                 fire: Callable[[], object] = fire) -> None:
            d = due()
            if d is not None and time.monotonic() >= d:
                fire()
        # steady clock: a node on sim time (lockstep) must not freeze its own schedule
        made.append((owner, owner.create_timer(period, poll, clock=steady)))
    ex = EventsExecutor(context=nodes[0].context)
    for n in nodes:
        ex.add_node(n)
    context = nodes[0].context
    try:
        while rclpy.ok(context=context) and not until():
            if intra is not None and intra.queue:
                intra.drain(time.monotonic() + 1e-3)
                ex.spin_once(timeout_sec=0.0)
            else:
                ex.spin_once(timeout_sec=0.05)
    except ExternalShutdownException:
        pass
    finally:
        for owner, timer in made:
            owner.destroy_timer(timer)
        for n in nodes:
            ex.remove_node(n)
        ex.shutdown(timeout_sec=0.0)



def open_spool(params: Values, node_name: str, intra: object = None) -> SpoolWriter | None:
    """This process's spool writer (eha_common.spool) when ``record.spool_dir`` is set and
    the node publishes over DDS only (processes layout), else None."""
    spool_dir = params['record.spool_dir']
    if not spool_dir or intra is not None:
        return None
    return SpoolWriter(spool_path(spool_dir, node_name))



def open_writers(node: Any, params: Values, topics: Iterable[str], intra: Any, profile: Any
                 ) -> tuple[SpoolWriter | None, dict[str, Writer]]:
    """(the node's spool, :func:`open_spool`; {topic: its Writer}) of a node's sampled
    output topics: each a JointState publisher at ``profile`` (the control QoS), the
    intra-process exchange ``intra`` and the spool (eha_common.intra.Writer)."""
    spool = open_spool(params, node.get_name(), intra)
    return spool, {t: Writer(node.create_publisher(JointState, t, profile), t, node.key,
                             intra, node.get_name(), spool=spool, lockstep=node.lockstep)
                   for t in topics}


def close_spool(node: Any) -> None:
    spool = getattr(node, 'spool', None)
    if spool is None:
        return
    spool.close()
    if spool.error:
        node.get_logger().error(f'recording: {spool.error}')
    else:
        node.get_logger().info(f'spool {spool.path}: {spool.count} samples')



def report_cpu(name: str, wall0: float, process0: float, thread0: float) -> None:
    """One line (stdout, the process's log): the CPU the process and its main thread used
    while spinning, and its resident memory now (bench/bench_nodes.py reads it)."""
    wall = time.monotonic() - wall0
    rss = 0
    try:
        with open('/proc/self/statm') as f:
            rss = int(f.read().split()[1]) * os.sysconf('SC_PAGE_SIZE')
    except (OSError, ValueError, IndexError):
        pass
    print(f'[{name}] cpu: wall={wall:.3f} process={time.process_time() - process0:.3f} '
          f'main_thread={time.thread_time() - thread0:.3f} rss_mb={rss / 2 ** 20:.1f}',
          flush=True)



def freeze_heap() -> None:
    """Move every object alive now (modules, nodes, cores: some 115000 with rclpy and the
    jitted laws loaded) out of the garbage collector's reach (``gc.freeze``), so that a
    full collection, which the run's surviving allocations trigger from time to time, scans
    only what was allocated since: 0.00 ms instead of 179 ms for the force loop's process
    (``gc.collect(2)``, measured), a pause of many periods in real time."""
    gc.collect()
    gc.freeze()



def run(make_nodes: Callable[[], Any], args: Sequence[str] | None = None, name: str = 'node',
        startup_errors: tuple[type[BaseException], ...] = (ParameterError,)) -> int:
    """``main`` of an executable (the ros2/examples pattern): create the node(s) that
    ``make_nodes()`` returns (one node or a list: the composed layout), spin them until one
    is done or SIGINT/SIGTERM, let each finish (last created first: the recorder drains and
    finalises its bag before the plant says goodbye) and return the highest exit code
    (2: a bad parameter, a wrong name in the block table or the registries
    (eha_common.blocks.check_references) or another ``startup_errors`` at start-up, one
    line).

    With ``EHA_PROFILE_DIR`` set in the environment, the spinning is profiled (cProfile on
    the main thread's CPU time) into ``<dir>/<name>.prof`` (how the logger's cost was
    found); the process's CPU and RSS are logged at the end either way (``report_cpu``)."""
    errors: tuple[type[BaseException], ...] = (BadReference, *startup_errors)
    code = 0
    nodes: list[Any] = []
    stop = {'flag': False}

    def on_signal(_signum: int, _frame: FrameType | None) -> None:
        stop['flag'] = True
    try:
        # own signal handling: the loop ends at the next wake-up and every node finishes
        rclpy.init(args=None if args is None else list(args),
                   signal_handler_options=rclpy.signals.SignalHandlerOptions.NO)
        signal.signal(signal.SIGINT, on_signal)
        signal.signal(signal.SIGTERM, on_signal)
        try:
            check_references()
            made = make_nodes()
            nodes = list(made) if isinstance(made, (list, tuple)) else [made]
            freeze_heap()
            cpu0 = (time.monotonic(), time.process_time(), time.thread_time())
            if os.environ.get('EHA_PROFILE_DIR'):
                prof = cProfile.Profile(time.thread_time)
                prof.enable()
            spin(nodes, until=lambda: stop['flag'] or any(n.done for n in nodes))
            if os.environ.get('EHA_PROFILE_DIR'):
                prof.disable()
                prof.dump_stats(os.path.join(os.environ['EHA_PROFILE_DIR'], name + '.prof'))
            report_cpu(name, *cpu0)
            for node in reversed(nodes):
                if hasattr(node, 'finish'):
                    node.finish()
            code = max((n.exit_status() if hasattr(n, 'exit_status') else
                        getattr(n, 'exit_code', 0) for n in nodes), default=0)
        except errors as exc:
            print(f'[{name}] error: {exc}', file=sys.stderr)
            code = 2
        finally:
            for node in nodes:
                node.destroy_node()
            rclpy.try_shutdown()
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except Exception:
        traceback.print_exc()
        code = 1
    return code
