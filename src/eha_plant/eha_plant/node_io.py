"""The ROS interface every EHA node shares: topic names, vector layouts, QoS, conversion.

Every sample message is a ``sensor_msgs/JointState`` stamped with the plant's sample time
t_k = k * Ts (seconds from the start of the run, in both timing modes). ``/eha/state`` uses
the joint convention (joint ``piston``: position z [m], velocity v [m/s], effort F = A P_L [N]);
every other topic is a stamped named vector: ``name`` lists the quantities, ``position`` holds
their values, ``velocity`` and ``effort`` stay empty (the convention topic_based_ros2_control
uses for joint-less quantities).
"""

import math

from builtin_interfaces.msg import Time
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState

from eha_plant import cdr

# Topic names (absolute, so a namespace on the command line does not split the graph).
STATE = '/eha/state'
REFERENCE = '/eha/reference'
TRUTH = '/eha/plant/truth'
SIGMA1 = '/eha/observer/sigma1'
SIGMA2 = '/eha/observer/sigma2'
DESIRED_FORCE = '/eha/position_loop/desired_force'
COMMAND = '/eha/force_loop/command'
CLOCK = '/clock'
DIAGNOSTICS = '/diagnostics'
INJECT_FAULT = '/eha/plant/inject_fault'

JOINT = 'piston'

# Named-vector layouts: topic -> quantity names (units in the README's topic table).
LAYOUTS = {
    REFERENCE: ('z_d', 'z_d_dot', 'z_d_ddot', 'z_d_dddot'),
    TRUTH: ('sigma1', 'sigma2', 'cf', 'p_l', 'fault_active'),
    SIGMA1: ('sigma1_hat',),
    SIGMA2: ('sigma2_hat',),
    DESIRED_FORCE: ('alpha2', 'alpha2_dot', 's', 'e1'),
    COMMAND: ('u', 'e3', 'wa_norm', 'wc_norm'),
}

# The sampled topics: one message per control step each (plus /clock in lockstep).
SAMPLED_TOPICS = (STATE, REFERENCE, TRUTH, SIGMA1, SIGMA2, DESIRED_FORCE, COMMAND)

# Control chain: reliable (no sample may be lost) and transient-local durability, so that a
# reader whose match completes just after the first samples were published still receives
# them (DDS discovery is asymmetric: the plant seeing every endpoint does not prove every pair
# has matched). The depth bounds the writers' history too: a reliable keep-last writer drops
# a sample that a reader has not acknowledged within `depth` newer samples.
# - lockstep: 2000 (2 s at 1 kHz), the slack a momentarily starved recorder has; with 100 a
#   full `eha compare` lost up to 19 of 30000 samples in two runs.
# - realtime: 100. When the recorder cannot keep up with 1 kHz (two cores are not enough for
#   both), a deep history makes the writers retransmit to it at the control chain's
#   priority and the chain misses its periods; the control timing wins, the bag then has
#   gaps (scoring warns).
def _reliable(depth):
    """Reliable, transient-local, keep-last ``depth``: every profile of the system."""
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=depth,
                      reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.TRANSIENT_LOCAL)


CONTROL_QOS = _reliable(2000)
REALTIME_CONTROL_QOS = _reliable(100)


def control_qos(mode):
    """QoS of the control chain for a timing mode ('lockstep' or 'realtime')."""
    return REALTIME_CONTROL_QOS if mode == 'realtime' else CONTROL_QOS


# Recorder: reliable with a deep queue, so a recorder that lags seconds behind drops nothing;
# transient-local to receive the publishers' history on a late match.
RECORDER_QOS = _reliable(20000)
CLOCK_QOS = _reliable(2000)


class BadMessage(ValueError):
    """A sample message that is malformed (wrong names or sizes) or non-finite."""


def stamp_of(t):
    """builtin_interfaces/Time for a sample time t [s] (exact for t = k * 1 ms)."""
    sec, nanosec = _split_ns(t)
    return Time(sec=sec, nanosec=nanosec)


def time_of(stamp):
    """Sample time [s] of a builtin_interfaces/Time."""
    return stamp.sec + stamp.nanosec * 1e-9


def state_msg(t, z, v, f):
    msg = JointState()
    msg.header.stamp = stamp_of(t)
    msg.name = [JOINT]
    msg.position = [float(z)]
    msg.velocity = [float(v)]
    msg.effort = [float(f)]
    return msg


def vector_msg(topic, t, values):
    """Stamped named vector for ``topic`` (layout LAYOUTS[topic])."""
    names = LAYOUTS[topic]
    if len(values) != len(names):
        raise BadMessage(f'{topic} takes {len(names)} values, got {len(values)}')
    msg = JointState()
    msg.header.stamp = stamp_of(t)
    msg.name = list(names)
    msg.position = [float(x) for x in values]
    return msg


# -- raw (serialized) messages: what the nodes actually exchange (see eha_plant.cdr) --------
_ENCODERS = {topic: cdr.Encoder(list(names), len(names)) for topic, names in LAYOUTS.items()}
_STATE_ENCODER = cdr.Encoder([JOINT], 1, 1, 1)


def _split_ns(t):
    ns = int(round(t * 1e9))
    return ns // 1_000_000_000, ns % 1_000_000_000


def encode_state(t, z, v, f):
    """Serialized /eha/state sample (bytes for Publisher.publish)."""
    return _STATE_ENCODER.encode(*_split_ns(t), (float(z),), (float(v),), (float(f),))


def encode_vector(topic, t, values):
    """Serialized stamped named vector for ``topic``."""
    names = LAYOUTS[topic]
    if len(values) != len(names):
        raise BadMessage(f'{topic} takes {len(names)} values, got {len(values)}')
    return _ENCODERS[topic].encode(*_split_ns(t), tuple(float(x) for x in values))


def decode_state(data):
    """(stamp [ns], (z, v, F)) of a serialized /eha/state; raises BadMessage."""
    try:
        sec, nsec, names, pos, vel, eff = cdr.decode(data)
    except ValueError as exc:
        raise BadMessage(str(exc)) from None
    if names != [JOINT] or len(pos) != 1 or len(vel) != 1 or len(eff) != 1:
        raise BadMessage(f'expected joint {JOINT!r} with one position, velocity and effort')
    values = (pos[0], vel[0], eff[0])
    if not all(math.isfinite(x) for x in values):
        raise BadMessage('non-finite state')
    return sec * 1_000_000_000 + nsec, values


def decode_vector(topic, data):
    """(stamp [ns], values in LAYOUTS[topic] order) of a serialized vector; BadMessage."""
    try:
        sec, nsec, names, pos, _, _ = cdr.decode(data)
    except ValueError as exc:
        raise BadMessage(str(exc)) from None
    expected = LAYOUTS[topic]
    if tuple(names) != expected or len(pos) != len(expected):
        raise BadMessage(f'{topic} expects names {list(expected)} with one position each')
    if not all(math.isfinite(x) for x in pos):
        raise BadMessage(f'non-finite value on {topic}')
    return sec * 1_000_000_000 + nsec, tuple(pos)
