"""plant_node: the simulated EHA (eq. 1-7) as a ROS 2 node.

Publishes the measured state, the scoring truth and (lockstep) ``/clock`` for every sample
t_k = k * Ts, receives the valve command u_k, and serves ``/eha/plant/inject_fault``
(std_srvs/SetBool) to start or clear the internal-leakage fault (eq. 5-6) while running.

Timing modes (parameter ``mode``):

- ``lockstep``: publish sample k, wait for the command stamped t_k, integrate to t_k+1,
  repeat. Deterministic; as fast as the slowest block allows. If no command arrives within
  ``lockstep.command_timeout`` wall-clock seconds the node exits with an error naming what
  is missing.
- ``realtime``: a 1/Ts wall-clock timer integrates with the latest command held. A command
  older than ``realtime.watchdog_periods`` periods sets the valve to 0 (warned, counted).

Timing statistics go to ``/diagnostics`` once a second and at the end.
"""

import sys
import time

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from eha_common.params import ParamSpec
from eha_common.ros_params import declare, validator
from eha_common.sampled_node import COMMON_PARAMS, HotLoop, run
from eha_common.timing_stats import TimingStats
from rclpy.node import Node
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_srvs.srv import SetBool

from eha_common import qos
from eha_common import topics as node_io
from eha_plant.disturbance import LumpedDisturbance
from eha_plant.fault import LeakageFault
from eha_plant.model_params import PLANT_MODEL_PARAMS, plant_parameters
from eha_plant.plant import EHAPlant

_D = LumpedDisturbance()

PARAMS = COMMON_PARAMS + PLANT_MODEL_PARAMS + (
    ParamSpec('rk4_substeps', 50, 'RK4 steps per control period (h = Ts / rk4_substeps).',
              min=1, max=10000, read_only=True),
    ParamSpec('duration', 30.0, 'Run length [s] of sim time; the node exits 0 at the end. '
              '0 runs until shut down.', min=0.0, max=1e6, read_only=True),
    ParamSpec('initial.z', 0.0, 'Initial piston position z(0) [m] (the scenarios use z_d(0)).',
              min=-10.0, max=10.0, read_only=True),
    ParamSpec('disturbance.enabled', True, 'Apply the lumped disturbances sigma1 and q_Le.'),
    ParamSpec('disturbance.friction_amp', _D.friction_amp,
              'Smoothed Coulomb friction amplitude in sigma1 [N].', min=0.0, max=1e6),
    ParamSpec('disturbance.friction_vel', _D.friction_vel,
              'Velocity scale of the tanh friction [m/s].', min=1e-9, max=10.0),
    ParamSpec('disturbance.load_amp', _D.load_amp, 'Sinusoidal load amplitude in sigma1 [N].',
              min=0.0, max=1e6),
    ParamSpec('disturbance.leak_amp', _D.leak_amp, 'Amplitude of the flow disturbance q_Le '
              '[m^3/s].', min=0.0, max=1e-3),
    ParamSpec('disturbance.omega', _D.omega, 'Angular frequency of load and q_Le [rad/s].',
              min=0.0, max=1e4),
    ParamSpec('fault.cf0', 3.5e-11, 'Leakage fault coefficient Cf0 [m^3/(s Pa^0.5)] (eq. 6).',
              min=0.0, max=1e-5),
    ParamSpec('fault.alpha', 10.0, 'Fault evolution rate alpha [1/s] (eq. 6).',
              min=1e-6, max=1e6),
    ParamSpec('fault.t0', -1.0, 'Scheduled fault onset T0 [s] of sim time; negative: none '
              '(use the inject_fault service instead).', min=-1.0, max=1e6),
    ParamSpec('lockstep.command_timeout', 5.0, 'Lockstep: wall-clock seconds to wait for the '
              'command of a step before stopping with an error.', min=0.01, max=3600.0),
    ParamSpec('startup.timeout', 30.0, 'Wall-clock seconds to wait for every node of the '
              'system to appear before the first step (lockstep: then stop with an error; '
              'realtime: start anyway).', min=0.0, max=3600.0),
    ParamSpec('startup.extra_subscribers', 0, 'Subscribers besides the control chain expected '
              'on every sampled topic before the first step (1 when a recorder runs).',
              min=0, max=100),
    ParamSpec('startup.settle', 0.5, 'Wall-clock seconds to wait after the graph is complete, '
              'so every publisher has matched every subscriber.', min=0.0, max=60.0),
    ParamSpec('realtime.watchdog_periods', 2, 'Realtime: a command older than this many '
              'periods is stale and the valve is set to 0.', min=1, max=100000),
    ParamSpec('realtime.max_catchup', 5, 'Realtime: periods the schedule may fall behind and '
              'catch up; further behind, it restarts from now.', min=0, max=1000),
    ParamSpec('publish_clock', True, 'Lockstep: publish /clock (sim time).'),
    ParamSpec('clock_divider', 10, 'Lockstep: publish /clock every this many samples (10: '
              '100 Hz sim clock at Ts = 1 ms; the nodes stamp and match samples by '
              'header.stamp, /clock only drives their timers and logs).', min=1, max=100000,
              read_only=True),
)

# (topic, publishers, control-chain subscribers) that must exist before step 0
# (docs/architecture.md section 2; this node is one of the command's subscribers).
_GRAPH = (
    (node_io.STATE, 1, 4),
    (node_io.COMMAND, 1, 2),
    (node_io.DESIRED_FORCE, 1, 2),
    (node_io.SIGMA1, 1, 1),
    (node_io.SIGMA2, 1, 1),
    (node_io.REFERENCE, 1, 0),
    (node_io.TRUTH, 1, 0),
)


_validate = validator(lambda v: (plant_parameters(v), _disturbance(v),
                                  LeakageFault(v['fault.cf0'], v['fault.alpha'])))


def _disturbance(v):
    return LumpedDisturbance(
        **{k.split('.', 1)[1]: v[k] for k in v if k.startswith('disturbance.')}).validate()


class PlantNode(Node):

    def __init__(self):
        super().__init__('plant')
        self.params = declare(self, PARAMS, validate=_validate, on_change=self._on_params)
        p = self.params
        self.ts = p['control_period']
        self.lockstep = p['mode'] == 'lockstep'
        self.n_steps = int(round(p['duration'] / self.ts)) if p['duration'] > 0 else None
        self.fault = LeakageFault(p['fault.cf0'], p['fault.alpha'],
                                  p['fault.t0'] if p['fault.t0'] >= 0 else None)
        self.plant = EHAPlant(plant_parameters(p), _disturbance(p), self.fault,
                              x0=(p['initial.z'], 0.0, 0.0), substeps=p['rk4_substeps'])
        # compile / load the jitted RK4 kernel now, not in the first (timed) period
        EHAPlant(self.plant.params, self.plant.disturbance, None,
                 substeps=self.plant.substeps).step(0.0, self.ts)
        self.k = 0
        self.u = 0.0
        self.u_step = -1           # step index of the command in use
        self.done = False
        self.exit_code = 0
        self.dropped = 0
        self.watchdog_trips = 0
        self.stats = TimingStats(self.ts)

        q = qos.control_qos(p['mode'])
        self.state_pub = self.create_publisher(JointState, node_io.STATE, q)
        self.truth_pub = self.create_publisher(JointState, node_io.TRUTH, q)
        self.clock_pub = (self.create_publisher(Clock, node_io.CLOCK, qos.CLOCK_QOS)
                          if self.lockstep and p['publish_clock'] else None)
        self.diag_pub = self.create_publisher(DiagnosticArray, node_io.DIAGNOSTICS, 10)
        self.command_sub = self.create_subscription(JointState, node_io.COMMAND,
                                                    self._on_command, q, raw=True)
        self._ts_ns = int(round(self.ts * 1e9))
        self.next_tick = None
        self.create_service(SetBool, node_io.INJECT_FAULT, self._on_inject_fault)

        self.started = False
        self._t_wait = time.monotonic()
        self._graph_ok_since = None
        self._last_progress = time.monotonic()
        self._startup_timer = self.create_timer(0.02, self._startup_check)
        self.create_timer(1.0, self._publish_diagnostics)
        self.get_logger().info(
            f'{p["mode"]} plant, Ts = {self.ts * 1e3:g} ms, '
            f'duration = {p["duration"]:g} s, waiting for the other nodes')

    # -- parameters ----------------------------------------------------------------------
    def _on_params(self, v):
        self.params = v
        self.fault.cf0 = v['fault.cf0']
        self.fault.alpha = v['fault.alpha']
        if v['fault.t0'] >= 0:
            self.fault.start(v['fault.t0'])
        self.plant = EHAPlant(plant_parameters(v), _disturbance(v), self.fault,
                              x0=self.plant.state, t0=self.plant.t,
                              substeps=self.plant.substeps)

    # -- start-up: wait until every block of the control chain is there ------------------
    def _graph_missing(self):
        extra = self.params['startup.extra_subscribers']
        missing = []
        for topic, pubs, subs in _GRAPH:
            if self.count_publishers(topic) < pubs:
                missing.append(f'publisher of {topic}')
            if self.count_subscribers(topic) < subs + extra:
                missing.append(f'{subs + extra} subscribers of {topic}')
        if self.clock_pub is not None and self.count_subscribers(node_io.CLOCK) < 4 + extra:
            missing.append(f'{4 + extra} subscribers of {node_io.CLOCK}')
        return missing

    def _startup_check(self):
        if self.started:
            return
        now = time.monotonic()
        missing = self._graph_missing()
        if missing:
            self._graph_ok_since = None
            if now - self._t_wait > self.params['startup.timeout']:
                text = ', '.join(missing)
                if self.lockstep:
                    self._fail(f'start-up timeout: still missing {text}')
                    return
                self.get_logger().warn(f'starting without: {text}')
            else:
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
        self._publish_sample()
        if self.lockstep:
            self._last_progress = time.monotonic()
            self.create_timer(0.05, self._lockstep_watchdog)
        else:
            self.next_tick = time.monotonic() + self.ts

    # -- publishing a sample -----------------------------------------------------------
    def _publish_sample(self):
        t = self.k * self.ts
        z, v, f = self.plant.state
        if self.clock_pub is not None and self.k % self.params['clock_divider'] == 0:
            self.clock_pub.publish(Clock(clock=qos.stamp_of(t)))
        self.stats.published(self.k, time.monotonic())
        self.state_pub.publish(node_io.encode_state(t, z, v, f))
        tr = self.plant.truth()
        self.truth_pub.publish(node_io.encode_vector(
            node_io.TRUTH, t, (tr.sigma1, tr.sigma2, tr.cf, tr.p_l,
                               1.0 if self.fault.active and t >= self.fault.t0 else 0.0)))

    def _advance(self, u):
        """Integrate [t_k, t_k+1] with u held, then publish sample k+1 (or finish)."""
        try:
            self.plant.step(u, self.ts)
        except (ValueError, FloatingPointError) as exc:
            self._fail(f'integration failed at step {self.k}: {exc}')
            return
        self.k += 1
        if self.n_steps is not None and self.k >= self.n_steps:
            self._finish()
            return
        self._publish_sample()

    # -- command input -------------------------------------------------------------------
    def _on_command(self, data):
        try:
            ns, values = node_io.decode_vector(node_io.COMMAND, data)
        except node_io.BadMessage as exc:
            self.dropped += 1
            self.get_logger().warn(f'dropped command: {exc} ({self.dropped} so far)',
                                   throttle_duration_sec=1.0)
            return
        u = values[0]
        k = round(ns / self._ts_ns)
        if not self.started or self.done:
            return
        self.stats.command(k, self.k, time.monotonic())
        if self.lockstep:
            if k != self.k:
                self.get_logger().warn(f'command for step {k} while at step {self.k}: ignored',
                                       throttle_duration_sec=1.0)
                return
            self._last_progress = time.monotonic()
            self._advance(u)
        elif k > self.u_step:
            self.u, self.u_step = u, k

    def _lockstep_watchdog(self):
        if self.done:
            return
        waited = time.monotonic() - self._last_progress
        if waited > self.params['lockstep.command_timeout']:
            missing = [t for t, pubs, _ in _GRAPH if self.count_publishers(t) < pubs]
            hint = f'; no publisher of {", ".join(missing)}' if missing else ''
            self._fail(f'no command for step {self.k} (t = {self.k * self.ts:.3f} s) on '
                       f'{node_io.COMMAND} within {waited:.2f} s{hint}')

    # -- real-time mode ------------------------------------------------------------------
    def spin_node(self):
        """Run until the scenario ends or fails (sample-driven; realtime: on a schedule)."""
        HotLoop(self, [self.command_sub]).spin(until=lambda: self.done,
                                                deadline=self.realtime_deadline,
                                                on_deadline=self.realtime_tick)
        time.sleep(0.2)  # let the last messages (final diagnostics) leave

    def realtime_deadline(self):
        return None if self.done else self.next_tick

    def realtime_tick(self):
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
            self.get_logger().warn(
                f'no fresh command for {self.k - self.u_step} periods: valve set to 0 '
                f'({self.watchdog_trips} periods so far)', throttle_duration_sec=1.0)
        self._advance(u)

    # -- fault service -------------------------------------------------------------------
    def _on_inject_fault(self, request, response):
        t = self.k * self.ts
        if request.data:
            if self.fault.active and t >= self.fault.t0:
                response.success = False
                response.message = (f'leakage fault already active since t = '
                                    f'{self.fault.t0:.3f} s; unchanged')
            else:
                self.fault.start(t)
                response.success = True
                response.message = (f'leakage fault started at t = {t:.3f} s '
                                    f'(cf0 = {self.fault.cf0:g}, alpha = {self.fault.alpha:g})')
        elif self.fault.active:
            self.fault.clear()
            response.success = True
            response.message = f'leakage fault cleared at t = {t:.3f} s'
        else:
            response.success = False
            response.message = 'no leakage fault active; unchanged'
        self.get_logger().info(response.message)
        return response

    # -- end of run, diagnostics ---------------------------------------------------------
    def _finish(self):
        self.done = True
        self._publish_diagnostics()
        s = self.stats.summary(time.monotonic())
        self.get_logger().info(
            f'run complete: t = {self.k * self.ts:.3f} s, {self.k} steps in '
            f'{s["wall_time"]:.2f} s wall ({s["speed_factor"]:.2f}x real time)')
        s.update(watchdog_trips=self.watchdog_trips, dropped_commands=self.dropped)
        self.get_logger().info('timing: ' + ' '.join(
            f'{k}={v:.6g}' if isinstance(v, float) else f'{k}={v}' for k, v in s.items()))

    def _fail(self, text):
        self.get_logger().error(text)
        self.exit_code = 1
        self.done = True
        self._publish_diagnostics()

    def _publish_diagnostics(self):
        if not self.started:
            return
        s = self.stats.summary(time.monotonic())
        if not self.done:
            self.get_logger().info(f'progress: t = {self.k * self.ts:.3f} s, '
                                   f'({s["speed_factor"]:.2f}x real time)')
        s.update(mode=self.params['mode'], dropped_commands=self.dropped,
                 watchdog_trips=self.watchdog_trips, steps=self.k)
        status = DiagnosticStatus(name='plant: timing', hardware_id='eha',
                                  level=DiagnosticStatus.OK, message='ok')
        if self.exit_code:
            status.level, status.message = DiagnosticStatus.ERROR, 'stopped with an error'
        elif self.watchdog_trips or s.get('late_commands', 0) or s.get('missed_commands', 0):
            status.level, status.message = DiagnosticStatus.WARN, 'late or missed commands'
        status.values = [KeyValue(key=k, value=(f'{v:.6g}' if isinstance(v, float) else str(v)))
                         for k, v in s.items()]
        arr = DiagnosticArray(status=[status])
        arr.header.stamp = qos.stamp_of(self.k * self.ts)
        self.diag_pub.publish(arr)


def main(args=None):
    return run(PlantNode, args)


if __name__ == '__main__':
    sys.exit(main())

