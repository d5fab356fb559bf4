"""The topic contract every EHA node shares: names, vector layouts, raw CDR conversion (no ROS).

Every sample message is a ``sensor_msgs/JointState`` stamped with the plant's sample time
t_k = k * Ts (seconds from the start of the run, in both timing modes). ``/eha/state`` uses
the joint convention (joint ``piston``: position z [m], velocity v [m/s], effort F = A P_L [N]);
every other topic is a stamped named vector: ``name`` lists the quantities, ``position`` holds
their values, ``velocity`` and ``effort`` stay empty (the convention topic_based_ros2_control
uses for joint-less quantities).
"""

import math

from eha_common import cdr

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

#: lockstep: the recorder acknowledges the last step it holds on every sampled topic
#: (stamped t_k; the plant never runs more than qos.RECORDER_WINDOW steps ahead of it)
RECORDER_PROGRESS = '/eha/recorder/progress'
LAYOUTS[RECORDER_PROGRESS] = ('messages',)

JOINT_STATE = 'sensor_msgs/msg/JointState'
CLOCK_TYPE = 'rosgraph_msgs/msg/Clock'
DIAGNOSTIC_ARRAY = 'diagnostic_msgs/msg/DiagnosticArray'

#: Every topic of the system that a recorder knows, with its message type.
TOPIC_TYPES = {**{t: JOINT_STATE for t in SAMPLED_TOPICS},
               CLOCK: CLOCK_TYPE, DIAGNOSTICS: DIAGNOSTIC_ARRAY}

#: Names of the /eha/state values (joint convention: position, velocity, effort).
STATE_FIELDS = ('z', 'v', 'F')
#: The named values of every sampled topic.
FIELDS = {STATE: STATE_FIELDS, **{t: LAYOUTS[t] for t in SAMPLED_TOPICS if t != STATE}}



class BadMessage(ValueError):
    """A sample message that is malformed (wrong names or sizes) or non-finite."""


# -- raw (serialized) messages: what the nodes actually exchange (see eha_plant.cdr) --------
_ENCODERS = {topic: cdr.Encoder(list(names), len(names)) for topic, names in LAYOUTS.items()}
_STATE_ENCODER = cdr.Encoder([JOINT], 1, 1, 1)


def split_ns(t):
    ns = int(round(t * 1e9))
    return ns // 1_000_000_000, ns % 1_000_000_000


def encode_state(t, z, v, f):
    """Serialized /eha/state sample (bytes for Publisher.publish)."""
    return _STATE_ENCODER.encode(*split_ns(t), (float(z),), (float(v),), (float(f),))


def encode_vector(topic, t, values):
    """Serialized stamped named vector for ``topic``."""
    names = LAYOUTS[topic]
    if len(values) != len(names):
        raise BadMessage(f'{topic} takes {len(names)} values, got {len(values)}')
    return _ENCODERS[topic].encode(*split_ns(t), tuple(float(x) for x in values))


def decode_state(data):
    """(stamp [ns], (z, v, F)) of a serialized /eha/state; raises BadMessage."""
    fast = _STATE_ENCODER.decode(data)
    if fast is not None:
        sec, nsec, values = fast
        if not all(math.isfinite(x) for x in values):
            raise BadMessage('non-finite state')
        return sec * 1_000_000_000 + nsec, values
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
    fast = _ENCODERS[topic].decode(data)
    if fast is not None:
        sec, nsec, pos = fast
        if not all(math.isfinite(x) for x in pos):
            raise BadMessage(f'non-finite value on {topic}')
        return sec * 1_000_000_000 + nsec, pos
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
