"""Synthetic EHA bags with known signals (for scoring, plots, replay and compare tests).

Built with the real writer (eha_analysis.bag_writer.BagWriter) from messages serialized by rclpy.
"""

from pathlib import Path

import numpy as np
import yaml
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from eha_analysis.bag_writer import TOPIC_TYPES, BagWriter
from rclpy.serialization import serialize_message
from rosgraph_msgs.msg import Clock

from eha_common import qos
from eha_common import topics as node_io

TS = 1e-3
TIMING = {'mode': 'lockstep', 'steps': 3000, 'speed_factor': 2.5,
          'period_jitter_p50_us': 12.0, 'latency_p99_us': 480.5, 'late_commands': 0}


#: the truth fields of the staged fault types (eha_common.registry; none acts here)
TRUTH_PAD = [0.0] * (len(node_io.LAYOUTS[node_io.TRUTH]) - 9)


def known_error(t):
    """1 mm for t < 1 s, 2 mm for 1 <= t < 2 s, -3 mm from 2 s (the fault onset)."""
    return np.where(t < 1.0 - 1e-9, 1e-3, np.where(t < 2.0 - 1e-9, 2e-3, -3e-3))


def make_bag(path, *, n=3000, controller='proposed', trajectory='vfs', case='case2',
             mode='lockstep', t_fault=2.0, error=known_error, skip_topics=(), scale=1.0,
             params=True, diagnostics=True, clock=True, flush_period=0.25, custom_data=None,
             drop=(), signed=False, chunk_size=1024 * 1024):
    """Write a bag of n samples (``drop``: sample indices left out on every sampled topic, a
    gap; ``signed``: the samples in the nodes' own fixed layout, blank tag, instead of
    rclpy's serialization); returns the per-sample arrays used."""
    path = Path(path)
    t = np.arange(n) * TS
    z_d = 0.01 * np.sin(np.pi * t)
    e = error(t) * scale
    z = z_d + e
    sigma1 = 10 * np.sin(np.pi * t)
    sigma2 = 1e4 * np.cos(np.pi * t)
    fault = (t >= t_fault - 1e-9).astype(float) if t_fault is not None else np.zeros(n)
    u = np.where(np.arange(n) % 2 == 0, 3.0, -3.0)
    wa = np.linspace(4.0, 7.5, n)
    wc = np.linspace(0.04, 0.25, n)
    topics = [tp for tp in TOPIC_TYPES if tp not in skip_topics]
    writer = BagWriter(path, {tp: TOPIC_TYPES[tp] for tp in topics}, flush_period=flush_period,
                       custom_data=custom_data, chunk_size=chunk_size)
    drop = set(drop)
    conn = writer.connections
    for k in range(n):
        tk = float(t[k])
        stamp = int(round(tk * 1e9)) + 1_000_000_000  # receive time: any monotonic clock
        msgs = {
            node_io.STATE: qos.state_msg(tk, z[k], 0.0, 0.0),
            node_io.REFERENCE: qos.vector_msg(node_io.REFERENCE, tk, [z_d[k], 0, 0, 0]),
            node_io.TRUTH: qos.vector_msg(node_io.TRUTH, tk,
                                              [sigma1[k], sigma2[k], 0.0, 0.0, fault[k],
                                               z[k], 0.0, 0.0, fault[k]] + TRUTH_PAD),
            node_io.SIGMA1: qos.vector_msg(node_io.SIGMA1, tk, [sigma1[k] + 0.5]),
            node_io.SIGMA2: qos.vector_msg(node_io.SIGMA2, tk, [sigma2[k] - 2.0]),
            node_io.DESIRED_FORCE: qos.vector_msg(node_io.DESIRED_FORCE, tk,
                                                      [0.0, 0.0, 0.0, e[k]]),
            node_io.COMMAND: qos.vector_msg(node_io.COMMAND, tk, [u[k], 0.0, wa[k], wc[k]]),
            node_io.ALARM: qos.vector_msg(node_io.ALARM, tk, [0.0, 0.0, 0.0, 1.0, 0.0, 0.0]),
        }
        if clock and node_io.CLOCK in conn:
            c = Clock()
            c.clock = qos.stamp_of(tk)
            writer.write(conn[node_io.CLOCK], stamp, serialize_message(c))
        for topic, msg in msgs.items():
            if topic in conn and k not in drop:
                writer.write(conn[topic], stamp, _signed(topic, msg) if signed
                             else serialize_message(msg))
        writer.maybe_flush()
    if diagnostics and node_io.DIAGNOSTICS in conn:
        arr = DiagnosticArray()
        arr.header.stamp = qos.stamp_of(float(t[-1]))
        status = DiagnosticStatus(name='plant: timing', hardware_id='eha', message='ok')
        status.values = [KeyValue(key=k, value=str(v)) for k, v in TIMING.items()]
        arr.status = [status]
        writer.write(conn[node_io.DIAGNOSTICS], stamp + 1, serialize_message(arr))
    writer.close()
    if params:
        (path / 'params.yaml').write_text(yaml.safe_dump(
            {'controller': controller, 'trajectory': trajectory, 'case': case, 'mode': mode}))
    return {'t': t, 'z': z, 'z_d': z_d, 'e': e, 'counts': writer.counts()}


def _signed(topic, msg):
    """The sample ``msg`` in the nodes' own layout (eha_common.topics), blank tag."""
    ns = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
    values = ((msg.position[0], msg.velocity[0], msg.effort[0]) if topic == node_io.STATE
              else tuple(msg.position))
    return node_io.encode_at(topic, ns, values)
