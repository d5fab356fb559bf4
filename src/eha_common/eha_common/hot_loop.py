"""Spinning the EHA nodes: a lean wait set on the control-chain subscriptions.

rclpy's executor rebuilds a wait set of every entity (parameter services, timers, ...) for
each callback, a few hundred microseconds per message here; at 1 kHz with several inputs per
node that alone exceeds the period. :class:`HotLoop` waits on the control-chain
subscriptions of one or several nodes (several: the composed layout, every block in one
process), takes their messages and calls the same callbacks, and lets a regular executor
serve everything else (parameters, services, timers) every ``housekeeping`` seconds.
``timers`` are (due, fire) pairs: ``due()`` returns the monotonic time at which ``fire()``
is next due, or None (the real-time plant's tick, the in-process recorder's drain).
"""

import time

import rclpy
from rclpy.executors import (
    ExternalShutdownException,
    ShutdownException,
    SingleThreadedExecutor,
    TimeoutException,
)
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy


class HotLoop:
    def __init__(self, nodes, subscriptions, housekeeping=0.1, timers=()):
        self.nodes = list(nodes)
        self.subs = list(subscriptions)
        self.housekeeping = housekeeping
        self.timers = list(timers)
        context = self.nodes[0].context
        self.context = context
        self.executor = SingleThreadedExecutor(context=context)
        for node in self.nodes:
            self.executor.add_node(node)
        self._ws = _rclpy.WaitSet(len(self.subs), 0, 0, 0, 0, 0, context.handle)
        self._by_pointer = {}

    def spin(self, until=lambda: False):
        context = self.context
        next_hk = time.monotonic()
        self._by_pointer = {sub.handle.pointer: sub for sub in self.subs}
        try:
            while rclpy.ok(context=context) and not until():
                try:
                    next_hk = self._spin_once(next_hk)
                except (_rclpy.RCLError, ExternalShutdownException):
                    if rclpy.ok(context=context):
                        raise
                    break  # SIGINT shut the context down between the check and the wait
        finally:
            for node in self.nodes:
                self.executor.remove_node(node)
            self.executor.shutdown(timeout_sec=0.0)

    def _housekeep_once(self):
        """Run one ready callback of the regular executor; False if none was ready."""
        try:
            handler, _entity, _node = self.executor.wait_for_ready_callbacks(timeout_sec=0.0)
        except (TimeoutException, ShutdownException):
            return False
        handler()
        return True

    def _spin_once(self, next_hk):
        now = time.monotonic()
        wake = next_hk
        for due, _ in self.timers:
            d = due()
            if d is not None and d < wake:
                wake = d
        if not self.subs:  # e.g. the recorder alone: only its timers and housekeeping
            time.sleep(max(0.0, wake - now))
            ready = ()
        else:
            ws = self._ws
            ws.clear_entities()
            for sub in self.subs:
                ws.add_subscription(sub.handle)
            ws.wait(int(max(0.0, wake - now) * 1e9))
            ready = ws.get_ready_entities('subscription')
        if ready:
            for pointer in ready:
                sub = self._by_pointer.get(pointer)
                if sub is None:
                    continue
                with sub.handle:
                    taken = sub.handle.take_message(sub.msg_type, sub.raw)
                if taken is not None:
                    sub.callback(taken[0])
        now = time.monotonic()
        for due, fire in self.timers:
            d = due()
            if d is not None and now >= d:
                fire()
        if now >= next_hk:
            # serve everything that is ready (parameters, services, timers of every node),
            # not just one callback: in the composed layout one process holds them all
            for _ in range(100):
                if not self._housekeep_once():
                    break
            next_hk = now + self.housekeeping
        return next_hk
