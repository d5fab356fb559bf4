"""plant_node: the plant block (eha_common.blocks) as a ROS 2 node; its core is
:class:`eha_plant.block.PlantCore` (eq. 1-7).

Publishes the measured state, the scoring truth and (lockstep) ``/clock`` for every sample
t_k = k * Ts, receives the valve command u_k, and serves ``/eha/plant/inject_fault``
(std_srvs/SetBool) to start or clear the internal-leakage fault (eq. 5-6) while running, and
``/eha/plant/faults/<type>`` for every other fault type of eha_common.registry.FAULT_TYPES
(docs/faults.md).

Timing modes (parameter ``mode``):

- ``lockstep``: publish sample k, wait for the command stamped t_k, integrate to t_k+1,
  repeat. Deterministic; as fast as the slowest block allows. If no command arrives within
  ``lockstep.command_timeout`` wall-clock seconds the node exits with an error naming what
  is missing. With ``lockstep.wait_for_recorder`` the plant never runs more than
  ``qos.RECORDER_WINDOW`` steps ahead of the step the recorder acknowledged on
  ``/eha/recorder/progress`` (so no writer history can overflow: lossless by construction),
  and at the end waits until the recorder holds every step. ``lockstep.max_speed`` (> 0)
  caps the run at that many times real time (a simulator's real-time factor).
- ``realtime``: a 1/Ts wall-clock schedule integrates with the latest command held. A command
  older than ``realtime.watchdog_periods`` periods sets the valve to 0 (warned, counted).

Start-up: the first sample goes out once every reader and writer the block table expects is
there (its own publishers matched, the command's writer matched, every other chain topic's
endpoints in the graph) and ``startup.settle`` has passed; after ``startup.timeout`` the node
stops with an error naming what is missing, in both modes (a real-time chain started without
the recorder's readers recorded nothing on the topics they lacked).
Timing statistics go to ``/diagnostics`` once a second and at the end.
"""

import sys
import time
from collections.abc import Callable
from typing import Any, cast

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from eha_common.guard import ChainGuard
from eha_common.intra import subscribe
from eha_common.node_params import NamedUndeclared, declare, validator
from eha_common.node_process import close_spool, open_writers, run
from eha_common.registry import FAULT_TYPES
from eha_common.sampled_node import RateLimitedLog
from eha_common.spool import clock_message
from eha_common.status import COMPLETE, PROGRESS, report
from eha_common.timing_stats import TimingStats
from rclpy.node import Node
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_srvs.srv import SetBool

from eha_common import blocks, qos
from eha_common import topics as T
from eha_plant.block import check
from eha_plant.plant_node_barrier import StartBarrier

BLOCK = blocks.PLANT


class PlantNode(NamedUndeclared, ChainGuard, StartBarrier, Node):

    def __init__(self, intra: Any = None, **node_kwargs: Any) -> None:
        super().__init__(BLOCK.name, **node_kwargs)
        self.intra = intra
        self.log = RateLimitedLog(self.get_logger())
        self.params = declare(self, BLOCK.param_specs(), validate=validator(check),
                              on_change=self._on_params)
        p = self.params
        self.ts = p['control_period']
        self.lockstep = p['mode'] == 'lockstep'
        self.n_steps = int(round(p['duration'] / self.ts)) if p['duration'] > 0 else None
        self.core = BLOCK.make_core(p, self.ts)
        self.core.warm_up()
        self.k = 0
        self.u = 0.0
        self.u_step = -1           # step index of the command in use
        self.done = False
        self.exit_code = 0
        self.rejected_stamps = 0
        self.watchdog_trips = 0
        self.stats = TimingStats(self.ts)
        self.guard_init([T.COMMAND])
        self.wait_recorder = self.lockstep and p['lockstep.wait_for_recorder']
        self.acked = -1            # last step the recorder holds on every sampled topic
        self.waiting: str | None = None  # 'recorder': held back by it, 'pace': by max_speed
        #: (step, wall time) the lockstep.max_speed schedule runs from
        self._pace_anchor: tuple[int, float] | None = None

        profile = qos.control_qos(p['mode'])
        self.spool, self._pubs = open_writers(self, p, BLOCK.outputs, intra, profile)
        self.clock_pub = (self.create_publisher(Clock, T.CLOCK, qos.CLOCK_QOS)
                          if self.lockstep and p['publish_clock'] else None)
        self.diag_pub = self.create_publisher(DiagnosticArray, T.DIAGNOSTICS, qos.DIAGNOSTICS_QOS)
        self.command_sub = subscribe(
            self, intra, JointState, T.COMMAND,
            lambda data: self.receive(T.COMMAND, data, self._command),
            lambda ns, v: self.receive_values(T.COMMAND, ns, v, self._command),
            profile, BLOCK.priority)
        subs = [self.command_sub]
        if self.wait_recorder:
            subs.append(subscribe(self, intra, JointState, T.RECORDER_PROGRESS,
                                  self._on_progress, self._progress, profile))
        self.hot_subscriptions = [sub for sub in subs if sub is not None]
        self._ts_ns = int(round(self.ts * 1e9))
        self.next_tick: float | None = None
        self.create_service(SetBool, T.INJECT_FAULT, self._on_inject_fault)
        for name, ftype in FAULT_TYPES.items():
            if ftype.service != T.INJECT_FAULT:
                self.create_service(SetBool, ftype.service, self._fault_service(name))

        self.started = False
        self._t_wait = time.monotonic()
        self._graph_ok_since: float | None = None
        self._last_progress = time.monotonic()
        self._startup_timer = self.create_timer(0.02, self._startup_check)
        self.create_timer(1.0, self._publish_diagnostics)
        self.get_logger().info(
            f'{p["mode"]} plant, Ts = {self.ts * 1e3:g} ms, '
            f'duration = {p["duration"]:g} s, waiting for the other nodes')

    # -- parameters ----------------------------------------------------------------------
    def _on_params(self, values: dict[str, Any]) -> None:
        if values['lockstep.max_speed'] != self.params['lockstep.max_speed']:
            self._pace_anchor = (self.k, time.monotonic())   # the new speed from here on
        self.params = values
        self.core.apply(values)

    # -- start-up: wait until every block of the control chain is there (StartBarrier) ---
    def _startup_check(self) -> None:
        if self.started:
            return
        now = time.monotonic()
        missing = self._graph_missing()
        if missing:
            self._graph_ok_since = None
            if now - self._t_wait > self.params['startup.timeout']:
                # real time too: a chain started without a reader (the recorder, on a machine
                # whose CPUs other real-time work held during discovery) ran and recorded
                # nothing on the topics it lacked
                self._fail(f'start-up timeout: still missing {"; ".join(missing)}')
            return
        elif self._graph_ok_since is None:
            self._graph_ok_since = now
            return
        elif now - self._graph_ok_since < self.params['startup.settle']:
            return
        self.started = True
        self._startup_timer.cancel()
        self.get_logger().info('all nodes present: starting')
        self.stats.start(time.monotonic())
        self._pace_anchor = (0, cast(float, self.stats.t_start))
        self._publish_sample()
        if self.lockstep:
            self._last_progress = time.monotonic()
            self.create_timer(0.05, self._lockstep_watchdog)
        else:
            self.next_tick = time.monotonic() + self.ts

    # -- publishing a sample -----------------------------------------------------------
    def _pace_time(self) -> float | None:
        """Lockstep with ``lockstep.max_speed``: when sample k may go out (None: at once)."""
        speed = self.params['lockstep.max_speed']
        if not self.lockstep or speed <= 0.0 or self._pace_anchor is None:
            return None
        k0, t0 = self._pace_anchor
        return t0 + (self.k - k0) * self.ts / speed

    def _paced(self) -> None:
        """The hot loop's timer: sample k's time has come."""
        if self.waiting == 'pace' and not self.done:
            self._last_progress = time.monotonic()
            self._publish_sample()

    def _publish_sample(self) -> None:
        if self.wait_recorder and self.k - self.acked > qos.RECORDER_WINDOW:
            self.waiting = 'recorder'
            return
        due = self._pace_time()
        if due is not None and time.monotonic() < due:
            self.waiting = 'pace'
            return
        self.waiting = None
        t = self.k * self.ts
        if self.clock_pub is not None and self.k % self.params['clock_divider'] == 0:
            self.clock_pub.publish(Clock(clock=qos.stamp_of(t)))
            if self.spool is not None:
                ns = int(round(t * 1e9))
                self.spool.add(T.CLOCK, ns, clock_message(ns))
        self.stats.published(self.k, time.monotonic())
        for topic, values in self.core.sample(self.k, t).items():
            self._pubs[topic].publish(t, values)

    def _advance(self, u: float) -> None:
        """Integrate [t_k, t_k+1] with u held, then publish sample k+1 (or finish)."""
        try:
            self.core.advance(u)
        except (ValueError, FloatingPointError) as exc:
            self._fail(f'integration failed at step {self.k}: {exc}')
            return
        self.k += 1
        if self.n_steps is not None and self.k >= self.n_steps:
            if self.wait_recorder and self.acked < self.k - 1:
                self.waiting = 'recorder at the end'
                return
            self._finish()
            return
        self._publish_sample()

    # -- inputs --------------------------------------------------------------------------
    def _on_progress(self, data: bytes) -> None:
        try:
            ns, _ = T.decode_vector(T.RECORDER_PROGRESS, data, self.key)
        except T.ForeignSample as exc:
            self.refuse_foreign(T.RECORDER_PROGRESS, exc)
            return
        except T.BadMessage:
            return
        self._progress(ns, None)

    def _progress(self, ns: int, _values: object) -> None:
        k = round(ns / self._ts_ns)
        if k <= self.acked:
            return
        self.acked = k
        self._last_progress = time.monotonic()
        if self.waiting == 'recorder' and self.k - self.acked <= qos.RECORDER_WINDOW:
            self._publish_sample()
        elif self.waiting == 'recorder at the end' and self.acked >= self.k - 1:
            self.waiting = None
            self._finish()

    def _command(self, ns: int, values: tuple[float, ...]) -> None:
        u = values[0]
        k = round(ns / self._ts_ns)
        if not self.started or self.done:
            return
        if k > self.k:  # a command for a sample not yet published: never valid
            self.rejected_stamps += 1
            self.log('stamp', f'command stamped for step {k} while at step {self.k}: '
                     f'refused ({self.rejected_stamps} so far)')
            return
        self.stats.command(k, self.k, time.monotonic())
        if self.lockstep:
            if k != self.k or self.waiting:
                return  # late duplicate of an earlier step (counted by the stats)
            self._last_progress = time.monotonic()
            self._advance(u)
        elif k > self.u_step:
            self.u, self.u_step = u, k

    def _lockstep_watchdog(self) -> None:
        if self.done:
            return
        waited = time.monotonic() - self._last_progress
        if self.waiting == 'pace':
            return
        if self.waiting:
            if waited > self.params['lockstep.recorder_timeout']:
                self._fail(f'the recorder acknowledged no step since {self.acked} for '
                           f'{waited:.2f} s (plant at step {self.k}): stopped so the bag '
                           f'loses nothing')
            return
        if waited > self.params['lockstep.command_timeout']:
            writer = blocks.writer_of(T.COMMAND).name
            gone = [f'{b.name} (writer of {t})' for b in blocks.DOWNSTREAM for t in b.outputs
                    if self.count_publishers(t) < 1]
            hint = f'; gone from the graph: {", ".join(gone)}' if gone else ''
            self._fail(f'no command for step {self.k} (t = {self.k * self.ts:.3f} s) from '
                       f'{writer} on {T.COMMAND} within {waited:.2f} s{hint}')

    # -- real-time mode ------------------------------------------------------------------
    def hot_timers(self) -> tuple[tuple[Callable[[], float | None], Callable[[], None],
                                         float], ...]:
        """(due, fire, period): the real-time tick; lockstep (sample-driven): the pace of
        ``lockstep.max_speed``."""
        if self.lockstep:
            return ((lambda: self._pace_time() if self.waiting == 'pace' else None,
                     self._paced, self.ts),)
        return ((self.realtime_deadline, self.realtime_tick, self.ts),)

    def realtime_deadline(self) -> float | None:
        return None if self.done else self.next_tick

    def realtime_tick(self) -> None:
        if self.done or self.next_tick is None:
            return
        now = time.monotonic()
        scheduled = self.next_tick
        self.next_tick += self.ts
        if now > self.next_tick + self.params['realtime.max_catchup'] * self.ts:
            self.next_tick = now + self.ts  # far behind: restart the schedule, no long burst
        self.stats.tick(self.k + 1, now, scheduled)
        stale = self.k - self.u_step >= self.params['realtime.watchdog_periods']
        u = self.u
        if stale:
            u = 0.0
            self.watchdog_trips += 1
            self.log('watchdog', f'no fresh command for {self.k - self.u_step} periods: '
                     f'valve set to 0 ({self.watchdog_trips} periods so far)')
        self._advance(u)

    def finish(self) -> None:
        close_spool(self)
        time.sleep(0.2)  # let the last messages (final diagnostics) leave

    # -- fault services (one per registry.FAULT_TYPES entry; docs/faults.md) ----------
    def _fault_service(self, name: str) -> Callable[[Any, Any], Any]:
        return lambda request, response: self._on_fault(name, request, response)

    def _on_fault(self, name: str, request: Any, response: Any) -> Any:
        """SetBool on a fault type's service: true starts it now, false clears it; a fault
        already acting (true) or none to clear (false) is refused with nothing changed."""
        t = self.k * self.ts
        profile = self.core.fault_profile(name)
        ftype = FAULT_TYPES[name]
        if request.data:
            if self.core.fault_active(t, name):
                response.success = False
                response.message = (f'{name} fault already active since t = '
                                    f'{profile.t0:.3f} s; unchanged')
            else:
                profile.start(t)
                shown = ', '.join(f'{p} = {self.params[ftype.param(p)]:g}'
                                  if not isinstance(self.params[ftype.param(p)], str)
                                  else f'{p} = {self.params[ftype.param(p)]}'
                                  for p in ftype.parameters if p not in ('t0', 't_clear'))
                response.success = True
                response.message = f'{name} fault started at t = {t:.3f} s ({shown})'
        elif profile.active:
            profile.clear()
            response.success = True
            response.message = f'{name} fault cleared at t = {t:.3f} s'
        else:
            response.success = False
            response.message = f'no {name} fault active; unchanged'
        self.get_logger().info(response.message)
        return response

    def _on_inject_fault(self, request: Any, response: Any) -> Any:
        return self._on_fault('leakage', request, response)

    # -- end of run, diagnostics ---------------------------------------------------------
    def _counters(self) -> dict[str, int]:
        return {'steps': self.k, 'watchdog_trips': self.watchdog_trips,
                'dropped_commands': self.dropped, 'rejected_stamps': self.rejected_stamps,
                'valve_clamps': self.core.clamped, 'foreign_samples': self.foreign_samples}

    def exit_status(self) -> int:
        return self.guard_exit(self.exit_code)

    def _finish(self) -> None:
        self.done = True
        self._publish_diagnostics()
        s: dict[str, Any] = self.stats.summary(time.monotonic())
        self.get_logger().info(
            f'run complete: t = {self.k * self.ts:.3f} s, {self.k} steps in '
            f'{s["wall_time"]:.2f} s wall ({s["speed_factor"]:.2f}x real time)')
        report(self.get_name(), COMPLETE, t=self.k * self.ts, speed=s['speed_factor'])
        s.update(self._counters())
        self.get_logger().info('timing: ' + ' '.join(
            f'{k}={v:.6g}' if isinstance(v, float) else f'{k}={v}' for k, v in s.items()))

    def _fail(self, text: str) -> None:
        self.get_logger().error(text)
        self.exit_code = 1
        self.done = True
        self._publish_diagnostics()

    def _publish_diagnostics(self) -> None:
        if not self.started:
            return
        s: dict[str, Any] = self.stats.summary(time.monotonic())
        if not self.done:
            self.get_logger().info(f'progress: t = {self.k * self.ts:.3f} s, '
                                   f'({s["speed_factor"]:.2f}x real time)')
            report(self.get_name(), PROGRESS, t=self.k * self.ts, speed=s['speed_factor'])
        s.update(mode=self.params['mode'], **self._counters())
        status = DiagnosticStatus(name='plant: timing', hardware_id='eha',
                                  level=DiagnosticStatus.OK, message='ok')
        if self.exit_code:
            status.level, status.message = DiagnosticStatus.ERROR, 'stopped with an error'
        elif self.watchdog_trips or s.get('late_commands', 0) or s.get('missed_commands', 0):
            status.level, status.message = DiagnosticStatus.WARN, 'late or missed commands'
        status.values = [KeyValue(key=k, value=(f'{v:.6g}' if isinstance(v, float) else str(v)))
                         for k, v in s.items()]
        guard = self.guard_status()
        arr = DiagnosticArray(status=[status] + ([guard] if guard is not None else []))
        arr.header.stamp = qos.stamp_of(self.k * self.ts)
        self.diag_pub.publish(arr)


def main(args: list[str] | None = None) -> int:
    return run(PlantNode, args, name='plant')


if __name__ == '__main__':
    sys.exit(main())
