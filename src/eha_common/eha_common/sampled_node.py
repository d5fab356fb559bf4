"""The ROS shell of every block downstream of the plant, derived from the block table.

A :class:`SampledNode` for block ``name`` (eha_common.blocks) declares the rows the block
owns, builds its core, subscribes to ``/eha/state`` and to the other blocks' outputs it reads,
matches them with :class:`~eha_common.step_sync.StepSync` (state of step k with the inputs
of step k-1), calls the core's ``compute`` and publishes its outputs stamped t_k.

Start barrier: before its first publication a node waits until every publisher it owns has
matched every reader the block table expects (plus ``startup.extra_subscribers``, the
recorder), so with volatile durability no reader misses step 0.
Malformed or non-finite messages are dropped, counted and warned about (throttled); an
exception in ``compute`` is logged and counted and never kills the node.
"""

import functools
import time
from collections.abc import Callable, Hashable
from typing import Any, cast

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.node import Node
from sensor_msgs.msg import JointState

from eha_common import blocks, qos
from eha_common import topics as T
from eha_common.guard import ChainGuard
from eha_common.hot_loop import drain, take
from eha_common.intra import subscribe
from eha_common.node_params import NamedUndeclared, declare, validator
from eha_common.node_process import close_spool, open_writers, run
from eha_common.step_sync import StepSync

#: real time: the depth of the readers of a block off the critical path (1 s at 1 kHz)
OFF_PATH_DEPTH = 1000


class SampledNode(NamedUndeclared, ChainGuard, Node):
    """The node of a downstream block; ``node_kwargs`` go to rclpy's Node (context, cli_args).

    Guards (eha_common.guard, issue #11): foreign writers and unsigned samples are refused and
    reported; stamps outside a window around the current step are refused and counted; in
    real time an input older than ``realtime.stale_periods`` periods is warned about at once
    and, where the core has a safe output (the force loop: valve 0), that is published
    instead."""

    def __init__(self, block_name: str, intra: Any = None, **node_kwargs: Any) -> None:
        self.block = blocks.block(block_name)
        super().__init__(self.block.name, **node_kwargs)
        self.intra = intra
        self.log = RateLimitedLog(self.get_logger())
        b = self.block
        self.params = declare(self, b.param_specs(),
                              validate=validator(lambda v: b.make_core(v, v['control_period'])),
                              on_change=self._on_params)
        p = self.params
        self.ts = p['control_period']
        self.lockstep = p['mode'] == 'lockstep'
        self.core = b.make_core(p, self.ts)
        # before the node's endpoints exist, so the plant (which starts once it sees them
        # all) never waits on a cold first step (real time: stale inputs, valve 0)
        b.warm_up(p, self.ts)
        lagged = [i for i in b.inputs if i.lag == 1]
        # real time: a state taken from a backlog may be up to the reader's depth ahead of
        # where the wall clock since the last one says: the window covers twice that
        #: real time: a block no other block reads (the fault monitor) steps through every
        #: state, in order (it may lag and catch up; its output skips no step)
        self.off_path = not any(blocks.readers_of(t) for t in b.outputs)
        #: its readers hold a second of backlog (QoS depth is not matched between writer and
        #: reader: the writers keep their own history of 100)
        read_profile = qos.control_qos(p['mode'])
        if self.off_path and not self.lockstep:
            read_profile = qos.reliable(OFF_PATH_DEPTH)
        self.sync = StepSync({i.name: len(T.FIELDS[i.topic]) for i in lagged},
                             lockstep=self.lockstep, ts=self.ts,
                             window=50 if self.lockstep else 2 * read_profile.depth,
                             every_state=self.off_path)
        self.guard_init([i.topic for i in b.inputs])
        self._stale: dict[str, int] = {}  # input name -> age when first reported stale
        self.compute_errors = 0
        self.exit_code = 0
        self.done = False
        profile = qos.control_qos(p['mode'])
        self.spool, self._pubs = open_writers(self, p, b.outputs, intra, profile)
        extra = p['startup.extra_subscribers']
        self._expected = {t: len(blocks.readers_of(t)) + extra for t in b.outputs}
        self._barrier_done = False
        # raw: the nodes decode and encode the CDR themselves (eha_common.cdr), several
        # times cheaper than rclpy's message objects at 1 kHz
        self._ts_ns = int(round(self.ts * 1e9))
        subs = [subscribe(self, intra, JointState, T.STATE,
                          lambda data: self.receive(T.STATE, data, self._state),
                          lambda ns, v: self.receive_values(T.STATE, ns, v, self._state),
                          read_profile, b.priority)]
        lagged_subs = []
        for i in lagged:
            handle = functools.partial(self._input, i.name, i.topic)

            def on_data(data: bytes, t: str = i.topic, h: Callable[..., object] = handle) -> Any:
                return self.receive(t, data, h)

            def on_values(ns: int, v: tuple[float, ...], t: str = i.topic,
                          h: Callable[..., object] = handle) -> Any:
                return self.receive_values(t, ns, v, h)
            lagged_subs.append(subscribe(self, intra, JointState, i.topic, on_data, on_values,
                                         read_profile, b.priority))
        lagged_subs = [sub for sub in lagged_subs if sub is not None]
        #: real time: the inputs of step k-1 are read when the state of step k arrives (they
        #: are taken from their readers then, not waited on: one wake-up of this process per
        #: step instead of one per input; the latest is what a real-time step uses anyway);
        #: lockstep: every input is waited on (a step needs them all)
        self.polled_subscriptions = [] if self.lockstep else lagged_subs
        self.hot_subscriptions = [sub for sub in subs if sub is not None] + \
            (lagged_subs if self.lockstep else [])
        self._diag_pub = self.create_publisher(DiagnosticArray, T.DIAGNOSTICS,
                                                 qos.DIAGNOSTICS_QOS)
        self.create_timer(1.0, self._publish_diagnostics)

    # -- callbacks -----------------------------------------------------------------------
    def _on_params(self, values: dict[str, Any]) -> None:
        self.params = values
        self.core.apply(values)

    def _poll_inputs(self) -> None:
        """Real time: take what the lagged inputs' readers hold (before a state is used)."""
        for sub in self.polled_subscriptions:
            drain(sub)

    def _state(self, ns: int, state: tuple[float, ...]) -> None:
        if self.polled_subscriptions:       # (the state came over DDS or in-process)
            self._poll_inputs()
        k = round(ns / self._ts_ns)
        if not self.sync.add_state(k, state, time.monotonic()):
            self._refused_stamp(T.STATE, k)
            return
        self._release()

    def _input(self, name: str, topic: str, ns: int, values: tuple[float, ...]) -> None:
        k = round(ns / self._ts_ns)
        if not self.sync.add_input(name, k, values):
            self._refused_stamp(topic, k)
            return
        self._release()

    def _refused_stamp(self, topic: str, k: int) -> None:
        if k >= self.sync.next_step - 1:  # outside the window, not merely late
            self.log(('stamp', topic),
                     f'{topic}: sample stamped for step {k} refused (at step '
                     f'{self.sync.next_step}; window {self.sync.window} steps; '
                     f'{self.sync.stats.rejected_stamps} refused so far)')

    def _check_ages(self, k: int, t: float, state: tuple[float, ...]) -> Any:
        """Realtime: warn about stale inputs; the core's safe output if one is stale."""
        limit = self.params['realtime.stale_periods']
        stale = {n: a for n, a in self.sync.ages.items() if a >= limit}
        for name, age in stale.items():
            if name not in self._stale:
                self._stale[name] = age
                topic = self.block.input(name).topic
                self.log(('stale', name),
                         f'input {name} ({topic}) is stale: {age} periods old at step {k}'
                         + ('; safe output (valve 0) until it is fresh again'
                            if hasattr(self.core, 'safe') else ''))
        for name in [n for n in self._stale if n not in stale]:
            del self._stale[name]
            self.log(('fresh', name), f'input {name} fresh again at step {k}', 'info')
        if stale and hasattr(self.core, 'safe'):
            return self.core.safe(k, t, state)
        return None

    def unmatched(self) -> list[tuple[str, int, int]]:
        """[(topic, matched, expected)] of this node's publishers still short of readers."""
        return [(t, self._pubs[t].get_subscription_count(), n)
                for t, n in self._expected.items() if self._pubs[t].get_subscription_count() < n]

    def _barrier(self) -> bool:
        """Wait (once) until every publisher has matched its expected readers (lockstep; in
        real time the chain never waits: it says who is missing and goes on)."""
        end = time.monotonic() + (self.params['startup.timeout'] if self.lockstep else 0.0)
        while True:
            missing = self.unmatched()
            if not missing:
                self._barrier_done = True
                return True
            if time.monotonic() > end:
                text = ', '.join(f'{t} has {m} of {n} readers' for t, m, n in missing)
                if self.lockstep:
                    self.get_logger().error(f'start barrier timed out: {text}')
                    self.exit_code, self.done = 1, True
                    return False
                self.get_logger().warn(f'starting without every reader: {text}')
                self._barrier_done = True
                return True
            time.sleep(0.005)

    def _release(self) -> None:
        for k, state, prev in self.sync.pop_ready():
            t = k * self.ts
            try:
                outputs = None if self.lockstep else self._check_ages(k, t, state)
                if outputs is None:
                    outputs = self.core.compute(k, t, state, prev)
            except Exception as exc:  # keep the node alive; the plant's watchdog notices
                self.compute_errors += 1
                self.log('compute', f'step {k}: {type(exc).__name__}: {exc}', 'error')
                continue
            if not self._barrier_done and not self._barrier():
                return
            for topic, values in outputs.items():
                self._pubs[topic].publish(t, values)
            events = getattr(self.core, 'events', None)
            if events:        # a core's events (the fault monitor's alarm): logged, and its
                for text in events:     # status on /diagnostics at once
                    self.get_logger().warn(text)
                events.clear()
                self._publish_diagnostics()

    def _publish_diagnostics(self) -> None:
        st = self.sync.stats
        status = DiagnosticStatus(level=DiagnosticStatus.OK, name=f'{self.get_name()}: inputs',
                                  message='ok', hardware_id='eha')
        if self.dropped or self.compute_errors:
            status.level = DiagnosticStatus.WARN
            status.message = 'dropped messages or failed steps'
        pairs = {'steps': st.released, 'dropped_messages': self.dropped,
                 'compute_errors': self.compute_errors, 'skipped_states': st.skipped_states,
                 'stale_inputs': st.stale_inputs, 'late_inputs': st.late_inputs,
                 'rejected_stamps': st.rejected_stamps, 'foreign_samples': self.foreign_samples}
        status.values = [KeyValue(key=k, value=str(v)) for k, v in pairs.items()]
        guard = self.guard_status()
        extra = []
        if hasattr(self.core, 'diagnostics'):  # a core's own status (the fault monitor)
            level, message, values = self.core.diagnostics()
            extra.append(DiagnosticStatus(
                level=bytes([level]), name=f'{self.get_name()}: status', message=message,
                hardware_id='eha', values=[KeyValue(key=k, value=str(v))
                                           for k, v in values.items()]))
        arr = DiagnosticArray(status=[status] + extra + ([guard] if guard is not None else []))
        arr.header.stamp = self.get_clock().now().to_msg()
        self._diag_pub.publish(arr)

    def exit_status(self) -> int:
        return self.guard_exit(self.exit_code)

    def finish(self, quiet: float = 0.1, timeout: float = 1.0) -> None:
        """End of the run: a real-time block off the critical path first steps through the
        states still waiting in its reader (until none arrived for ``quiet`` seconds, at
        most ``timeout``), then the spool file (if any) is closed, complete on disk."""
        if not self.lockstep and self.off_path and not self.done:
            end = time.monotonic() + timeout
            last = time.monotonic()
            subs = [s for s in self.hot_subscriptions]
            while time.monotonic() - last < quiet and time.monotonic() < end:
                got = False
                for sub in subs:
                    taken = take(sub)
                    if taken is not None:
                        sub.callback(taken)
                        got = True
                if got:
                    last = time.monotonic()
                else:
                    time.sleep(0.005)
        close_spool(self)

    # -- spinning ------------------------------------------------------------------------
    def hot_timers(self) -> tuple[tuple[Callable[[], float | None], Callable[[], object],
                                         float], ...]:
        """(due, fire, period) triples for the loop; none for a sample-driven block."""
        return ()


class RateLimitedLog:
    """A repeated log line, limited before rclpy is called: at most one per key and
    ``period`` seconds, the next one saying how many were left out.

    rclpy's logger costs 0.3-1.6 ms of CPU per call whether its own throttle suppresses the
    line or not (it looks up the caller's source file with ``inspect`` before any filter;
    measured with cProfile in the real-time plant: 1.6 ms a call on the loaded 2-core
    machine). A warning per period (the watchdog, stale inputs) then takes more than the
    period itself, at the chain's real-time priority: each late period made the next one
    later. Here a suppressed line costs a dictionary lookup."""

    def __init__(self, logger: Any, period: float = 1.0,
                 clock: Callable[[], float] = time.monotonic) -> None:
        self.logger, self.period, self.clock = logger, float(period), clock
        self._last: dict[Hashable, float] = {}
        self._left_out: dict[Hashable, int] = {}

    def __call__(self, key: Hashable, text: str, level: str = 'warn') -> bool:
        now = self.clock()
        last = self._last.get(key)
        if last is not None and now - last < self.period:
            self._left_out[key] = self._left_out.get(key, 0) + 1
            return False
        self._last[key] = now
        n = self._left_out.pop(key, 0)
        if n:
            text += f' ({n} more like this in the last {now - cast(float, last):.1f} s)'
        # one call site per severity: rclpy refuses a call site whose severity changes
        if level == 'info':
            self.logger.info(text)
        elif level == 'error':
            self.logger.error(text)
        else:
            self.logger.warn(text)
        return True


def block_main(block_name: str) -> Callable[..., int]:
    """``main(args)`` of the executable of a downstream block."""
    def main(args: list[str] | None = None) -> int:
        return run(lambda: SampledNode(block_name), args, name=block_name)
    return main
