"""Spinning the EHA nodes: a lean wait set on the control-chain subscriptions.

rclpy's executor rebuilds a wait set of every entity (parameter services, timers, ...) for
each callback, a few hundred microseconds per message here; at 1 kHz with several inputs per
node that alone exceeds the period. :class:`HotLoop` waits on the control-chain
subscriptions of one or several nodes (several: the composed layout, every block in one
process), takes their messages and calls the same callbacks, and lets a regular executor
serve everything else (parameters, services, timers) every ``housekeeping`` seconds (0.25:
a pass costs a few hundred microseconds of rclpy's Python and evicts the chain's caches; the
processes layout in lockstep with the recorder ran 2 % faster than at 0.1 s, six ABBA pairs of
``bench_nodes.py --duration 15 --only layout=processes,mode=lockstep,recorder=on``; a node's
timers, the guard's 0.2 s check and the plant's watchdog among them, fire at most this often).
``timers`` are (due, fire) pairs: ``due()`` returns the monotonic time at which ``fire()``
is next due, or None (the real-time plant's tick, the in-process recorder's drain).
``intra`` (the composed layout): the process's in-process deliveries
(:class:`eha_common.intra.IntraProcess`), run before each wait.

rclpy's private API is used here and nowhere else in the project (:func:`take` and
:func:`drain` are what the other shells call): ``rclpy.impl.implementation_singleton``'s
``WaitSet`` and ``RCLError``, and a subscription's ``handle`` (``take_message``, ``pointer``).
It is valid for the rclpy release ``RCLPY_VERSION`` (test/core/test_rclpy_private_api.py
fails, naming what to re-check, when another one is installed).
"""

import math
import time
from collections.abc import Callable, Iterable, Sequence
from typing import Any

import rclpy
from rclpy.executors import (
    ExternalShutdownException,
    ShutdownException,
    SingleThreadedExecutor,
    TimeoutException,
)
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy

#: (distribution, version) of the rclpy this module's private API use was checked against
#: (the wheel requirements.lock pins)
RCLPY_VERSION = ('ros-rclpy', '7.1.6')

#: a timer of the loop: (due() -> monotonic time it is next due or None, fire())
Timer = tuple[Callable[[], float | None], Callable[[], object]]


def take(sub: Any, guarded: bool = False) -> Any:
    """The next message waiting in the reader of ``sub`` (an rclpy Subscription; the bytes
    of a raw one), or None; ``guarded``: hold the handle while taking (a thread other than
    the one that destroys the node takes)."""
    handle = sub.handle
    if guarded:
        with handle:
            taken = handle.take_message(sub.msg_type, sub.raw)
    else:
        taken = handle.take_message(sub.msg_type, sub.raw)
    return None if taken is None else taken[0]


def drain(sub: Any) -> None:
    """Take every message waiting in the reader of ``sub`` and call its callback on each
    (no ``with handle``: only the calling thread destroys the node, after spin)."""
    handle, msg_type, raw, callback = sub.handle, sub.msg_type, sub.raw, sub.callback
    while True:
        taken = handle.take_message(msg_type, raw)
        if taken is None:
            break
        callback(taken[0])


class HotLoop:
    #: composed layout: the longest the in-process queue runs before the DDS readers are polled
    poll_period = 1e-3
    #: real time: a housekeeping callback (a few hundred microseconds for rclpy's executor)
    #: starts only this long before the next timer (the tick) is due...
    guard_time = 4e-4
    #: ...unless none was served for this long
    max_delay = 0.5
    #: how often [s] the loop asks whether the context is still up (rclpy.ok takes a lock;
    #: a shut-down context also makes the next wait fail, which ends the loop at once)
    ok_period = 0.01

    def __init__(self, nodes: Iterable[Any], subscriptions: Iterable[Any],
                 housekeeping: float = 0.25, timers: Iterable[Timer] = (), intra: Any = None,
                 realtime: bool = False) -> None:
        self.nodes = list(nodes)
        self.intra = intra
        #: real time: housekeeping keeps clear of the next tick (lockstep: no deadlines)
        self.guard = self.guard_time if realtime else 0.0
        self.subs = list(subscriptions)
        self.housekeeping = housekeeping
        self.timers = list(timers)
        context = self.nodes[0].context
        self.context = context
        self.executor = SingleThreadedExecutor(context=context)
        for node in self.nodes:
            self.executor.add_node(node)
        self._ws = _rclpy.WaitSet(len(self.subs), 0, 0, 0, 0, 0, context.handle)
        self._by_pointer: dict[Any, tuple[Any, Any, bool, Callable[[Any], object]]] = {}
        self._handles: Sequence[Any] = ()
        #: lockstep: a ready reader is drained (its backlog in one wake-up); real time: one
        #: message per reader and wake-up, so that a timer (the plant's tick) is never late
        self.drain_ready = not realtime
        self._served = time.monotonic()

    def spin(self, until: Callable[[], bool] = lambda: False) -> None:
        context = self.context
        next_hk = time.monotonic()
        # what each wait and take needs, looked up once (the wait set is rebuilt per wait)
        self._handles = tuple(sub.handle for sub in self.subs)
        self._by_pointer = {sub.handle.pointer: (sub.handle, sub.msg_type, sub.raw, sub.callback)
                            for sub in self.subs}
        ok_at = 0.0
        try:
            while not until():
                now = time.monotonic()
                if now >= ok_at:
                    if not rclpy.ok(context=context):
                        break
                    ok_at = now + self.ok_period
                try:
                    next_hk = self._spin_once(next_hk, now)
                except (_rclpy.RCLError, ExternalShutdownException):
                    if rclpy.ok(context=context):
                        raise
                    break  # SIGINT shut the context down between the check and the wait
        finally:
            for node in self.nodes:
                self.executor.remove_node(node)
            self.executor.shutdown(timeout_sec=0.0)

    def _housekeep_once(self) -> bool:
        """Run one ready callback of the regular executor; False if none was ready."""
        try:
            handler, _, _ = self.executor.wait_for_ready_callbacks(timeout_sec=0.0)
        except (TimeoutException, ShutdownException):
            return False
        handler()
        return True

    def _wait(self, timeout_ns: int) -> Any:
        """Wait at most ``timeout_ns`` for the hot subscriptions; -> the ready ones."""
        ws = self._ws
        ws.clear_entities()
        for handle in self._handles:
            ws.add_subscription(handle)
        ws.wait(timeout_ns)
        return ws.get_ready_entities('subscription')

    def _spin_once(self, next_hk: float, now: float) -> float:
        timer: float = math.inf  # the next timer due
        for due, _ in self.timers:
            d = due()
            if d is not None and d < timer:
                timer = d
        wake = min(timer, next_hk)
        intra = self.intra
        ready: Any
        if intra is not None and intra.queue:
            # the composed layout's in-process deliveries first, until a timer is due; the
            # DDS readers (topics written in other processes) are polled at least once a
            # millisecond meanwhile; housekeeping waits for the queue (see below)
            intra.drain(min(timer, now + self.poll_period))
            ready = self._wait(0) if self.subs else ()
        elif not self.subs:  # e.g. the recorder alone: only its timers and housekeeping
            time.sleep(max(0.0, wake - now))
            ready = ()
        else:
            ready = self._wait(int(max(0.0, wake - now) * 1e9))
        if ready:
            entries, drain = self._by_pointer, self.drain_ready
            for pointer in ready:
                entry = entries.get(pointer)
                if entry is None:
                    continue
                handle, msg_type, raw, callback = entry
                while True:
                    # (no ``with handle``: only this thread destroys the nodes, after spin)
                    taken = handle.take_message(msg_type, raw)
                    if taken is None:
                        break
                    callback(taken[0])
                    if not drain:
                        break
        now = time.monotonic()
        for due, fire in self.timers:
            d = due()
            if d is not None and now >= d:
                fire()
                if intra is not None and intra.queue:
                    break  # what it published goes first (the plant's tick: the chain)
        # the chain's pending deliveries first (real time: they end well before the next
        # tick); a queue that never empties (lockstep) waits at most one more period
        if now >= next_hk and (intra is None or not intra.queue
                               or now - next_hk > self.housekeeping):
            next_hk = self._housekeep(now)
        return next_hk

    def _housekeep(self, now: float) -> float:
        """Serve what is ready (parameters, services, timers of every node: in the composed
        layout one process holds them all), one callback at a time while the next timer
        (the real-time plant's tick) is at least ``guard_time`` away; -> when to look again.
        A callback is served anyway once none was for ``max_delay`` seconds."""
        for _ in range(100):
            nxt = min((d for d in (due() for due, _ in self.timers) if d is not None),
                      default=None) if self.guard else None
            if (nxt is not None and nxt - now < self.guard
                    and now - self._served < self.max_delay):
                return nxt + 1e-5           # right after that timer (and what it starts)
            if not self._housekeep_once():
                self._served = now
                return now + self.housekeeping
            self._served = now = time.monotonic()
        return now
