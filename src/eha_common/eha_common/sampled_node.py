"""Shell shared by the four blocks downstream of the plant (observers, loops).

A :class:`SampledNode` subscribes to ``/eha/state`` and to the other blocks' outputs it
needs, matches them with :class:`~eha_common.step_sync.StepSync` (state of step k with the
inputs of step k-1), calls the subclass's ``compute`` and publishes its outputs stamped t_k.
Malformed or non-finite messages are dropped, counted and warned about (throttled); an
exception in ``compute`` is logged and counted and never kills the node.
"""

import sys
import time
import traceback

import rclpy
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
from rclpy.node import Node
from sensor_msgs.msg import JointState

from eha_common import qos
from eha_common import topics as node_io
from eha_common.params import ParameterError, ParamSpec
from eha_common.ros_params import declare
from eha_common.step_sync import StepSync

COMMON_PARAMS = (
    ParamSpec('mode', 'lockstep', 'Timing mode: lockstep (wait for every input of the step, '
              'deterministic) or realtime (use the latest inputs at once).',
              choices=('lockstep', 'realtime'), read_only=True),
    ParamSpec('control_period', 0.001, 'Control period Ts [s]; stamps are k * Ts.',
              min=1e-5, max=1.0, read_only=True),
)


class SampledNode(Node):
    """Base class: ``inputs`` maps an input name to its topic (layouts from node_io)."""

    #: input name -> topic; filled by subclasses
    INPUTS = {}
    #: topics this node publishes (named vectors)
    OUTPUTS = ()

    def __init__(self, node_name, specs, validate=None):
        super().__init__(node_name)
        self.params = declare(self, COMMON_PARAMS + tuple(specs), validate=validate,
                              on_change=self._on_params)
        self.ts = self.params['control_period']
        self.sync = StepSync({name: len(node_io.LAYOUTS[topic])
                              for name, topic in self.INPUTS.items()},
                             lockstep=self.params['mode'] == 'lockstep')
        self.dropped = 0
        self.compute_errors = 0
        profile = qos.control_qos(self.params['mode'])
        self._pubs = {t: self.create_publisher(JointState, t, profile)
                      for t in self.OUTPUTS}
        # raw: the nodes decode and encode the CDR themselves (eha_plant.cdr), which is
        # several times cheaper than rclpy's message objects at 1 kHz
        self._ts_ns = int(round(self.ts * 1e9))
        self.hot_subscriptions = [self.create_subscription(
            JointState, node_io.STATE, self._on_state, profile, raw=True)]
        for name, topic in self.INPUTS.items():
            self.hot_subscriptions.append(self.create_subscription(
                JointState, topic, lambda data, n=name, t=topic: self._on_input(n, t, data),
                profile, raw=True))
        self.done = False
        self._diag_pub = self.create_publisher(DiagnosticArray, node_io.DIAGNOSTICS, 10)
        self.create_timer(1.0, self._publish_diagnostics)

    # -- subclass interface ------------------------------------------------------------
    def compute(self, k, t, state, prev):
        """Return {topic: values} for step k; ``prev`` holds the inputs of step k-1."""
        raise NotImplementedError

    def apply_params(self, values):
        """Accepted live parameter change: takes effect at the next step."""

    # -- callbacks -----------------------------------------------------------------------
    def _on_params(self, values):
        self.params = values
        self.apply_params(values)

    def _drop(self, topic, reason):
        self.dropped += 1
        self.get_logger().warn(f'dropped message on {topic}: {reason} ({self.dropped} so far)',
                               throttle_duration_sec=1.0)

    def _on_state(self, data):
        try:
            ns, state = node_io.decode_state(data)
        except node_io.BadMessage as exc:
            self._drop(node_io.STATE, exc)
            return
        self.sync.add_state(round(ns / self._ts_ns), state)
        self._release()

    def _on_input(self, name, topic, data):
        try:
            ns, values = node_io.decode_vector(topic, data)
        except node_io.BadMessage as exc:
            self._drop(topic, exc)
            return
        self.sync.add_input(name, round(ns / self._ts_ns), values)
        self._release()

    def _release(self):
        for k, state, prev in self.sync.pop_ready():
            t = k * self.ts
            try:
                outputs = self.compute(k, t, state, prev)
            except Exception as exc:  # keep the node alive; the plant's watchdog notices
                self.compute_errors += 1
                self.get_logger().error(f'step {k}: {type(exc).__name__}: {exc}',
                                        throttle_duration_sec=1.0)
                continue
            for topic, values in outputs.items():
                self._pubs[topic].publish(node_io.encode_vector(topic, t, values))

    def _publish_diagnostics(self):
        st = self.sync.stats
        status = DiagnosticStatus(level=DiagnosticStatus.OK, name=f'{self.get_name()}: inputs',
                                  message='ok', hardware_id='eha')
        if self.dropped or self.compute_errors:
            status.level = DiagnosticStatus.WARN
            status.message = 'dropped messages or failed steps'
        pairs = {'steps': st.released, 'dropped_messages': self.dropped,
                 'compute_errors': self.compute_errors, 'skipped_states': st.skipped_states,
                 'stale_inputs': st.stale_inputs, 'late_inputs': st.late_inputs}
        status.values = [KeyValue(key=k, value=str(v)) for k, v in pairs.items()]
        arr = DiagnosticArray(status=[status])
        arr.header.stamp = self.get_clock().now().to_msg()
        self._diag_pub.publish(arr)


class HotLoop:
    """Spin a node with a lean wait set on its control-chain subscriptions.

    rclpy's executor rebuilds a wait set of every entity (parameter services, timers, ...)
    for each callback, a few hundred microseconds per message here; at 1 kHz with several
    inputs per node that alone exceeds the period. The hot loop waits on the control-chain
    subscriptions only, takes their messages and calls the same callbacks, and lets the
    regular executor serve everything else (parameters, services, timers) every
    ``housekeeping`` seconds. ``deadline()`` may return a monotonic time at which
    ``on_deadline()`` is due (the real-time plant's tick).
    """

    def __init__(self, node, subscriptions, housekeeping=0.1):
        self.node = node
        self.subs = list(subscriptions)
        self.housekeeping = housekeeping
        self.executor = SingleThreadedExecutor(context=node.context)
        self.executor.add_node(node)
        self._ws = _rclpy.WaitSet(len(self.subs), 0, 0, 0, 0, 0, node.context.handle)

    def spin(self, until=lambda: False, deadline=None, on_deadline=None):
        context = self.node.context
        next_hk = time.monotonic()
        while rclpy.ok(context=context) and not until():
            try:
                next_hk = self._spin_once(next_hk, deadline, on_deadline)
            except (_rclpy.RCLError, ExternalShutdownException):
                if rclpy.ok(context=context):
                    raise
                break  # SIGINT shut the context down between the check and the wait: done
        self.executor.remove_node(self.node)
        self.executor.shutdown(timeout_sec=0.0)

    def _spin_once(self, next_hk, deadline, on_deadline):
        now = time.monotonic()
        wake = next_hk
        due = deadline() if deadline is not None else None
        if due is not None:
            wake = min(wake, due)
        ws = self._ws
        ws.clear_entities()
        for sub in self.subs:
            ws.add_subscription(sub.handle)
        ws.wait(int(max(0.0, wake - now) * 1e9))
        ready = ws.get_ready_entities('subscription')
        if ready:
            for sub in self.subs:
                if sub.handle.pointer in ready:
                    with sub.handle:
                        taken = sub.handle.take_message(sub.msg_type, sub.raw)
                    if taken is not None:
                        sub.callback(taken[0])
        now = time.monotonic()
        if due is not None and now >= due:
            on_deadline()
        if now >= next_hk:
            self.executor.spin_once(timeout_sec=0.0)
            next_hk = now + self.housekeeping
        return next_hk


def run(node_class, args=None):
    """``main`` of a node executable (the ros2/examples pattern); exit 2 on bad parameters."""
    code = 0
    try:
        rclpy.init(args=args)
        node = None
        try:
            node = node_class()
            if hasattr(node, 'spin_node'):
                node.spin_node()
            else:
                HotLoop(node, node.hot_subscriptions).spin()
            code = getattr(node, 'exit_code', 0)
        except ParameterError as exc:
            print(f'[{node_class.__name__}] parameter error: {exc}', file=sys.stderr)
            code = 2
        finally:
            if node is not None:
                node.destroy_node()
            rclpy.try_shutdown()
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except Exception:
        traceback.print_exc()
        code = 1
    return code
