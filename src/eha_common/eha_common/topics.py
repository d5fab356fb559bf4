"""The topic contract every EHA node shares: names, vector layouts, raw CDR conversion (no ROS).

Every sample message is a ``sensor_msgs/JointState`` stamped with the plant's sample time
t_k = k * Ts (seconds from the start of the run, in both timing modes). ``/eha/state`` uses
the joint convention (joint ``piston``: position z [m], velocity v [m/s], effort F = A P_L [N]);
every other topic is a stamped named vector: ``name`` lists the quantities, ``position`` holds
their values, ``velocity`` and ``effort`` stay empty (the convention topic_based_ros2_control
uses for joint-less quantities).
"""

import hashlib
import hmac
import math

from eha_common import cdr, registry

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
ALARM = '/eha/monitor/alarm'
INJECT_FAULT = '/eha/plant/inject_fault'

JOINT = 'piston'

# Named-vector layouts: topic -> quantity names (units in the README's topic table).
LAYOUTS = {
    REFERENCE: ('z_d', 'z_d_dot', 'z_d_ddot', 'z_d_dddot'),
    # then fault_code (the bits of the fault types acting, eha_common.registry.FAULT_TYPES)
    # and the truth fields of every staged fault type (docs/faults.md)
    TRUTH: ('sigma1', 'sigma2', 'cf', 'p_l', 'fault_active', 'z_true', 'v_true', 'F_true',
            'fault_code', *registry.staged_truth_fields()),
    SIGMA1: ('sigma1_hat',),
    SIGMA2: ('sigma2_hat',),
    DESIRED_FORCE: ('alpha2', 'alpha2_dot', 's', 'e1'),
    COMMAND: ('u', 'e3', 'wa_norm', 'wc_norm'),
    # the fault monitor (docs/faults.md): latched alarm, bits of the detected types, estimates
    ALARM: ('alarm', 'alarm_code', 'cf_hat', 'rho_hat', 'bias_hat', 'kin_residual'),
}

# The sampled topics: one message per control step each (plus /clock in lockstep).
SAMPLED_TOPICS = (STATE, REFERENCE, TRUTH, SIGMA1, SIGMA2, DESIRED_FORCE, COMMAND, ALARM)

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


class ForeignSample(BadMessage):
    """A sample whose authentication tag does not match: not written by this run's nodes."""


#: ``header.frame_id`` of every sample carries a 16-character tag: with a run key (the
#: environment variable ``EHA_RUN_KEY``, hex: one random key per run, which the bringup and the
#: launch file give every process; environment, not a parameter, so it is not readable over
#: the ROS graph) it is a keyed BLAKE2b MAC of the topic, the stamp and the values, so a
#: writer that does not hold the key cannot inject a sample that a node accepts; without a
#: key it is sixteen '0' and nothing is checked (DDS Security is not in these wheels).
TAG_LEN = 16
KEY_ENV = 'EHA_RUN_KEY'


# -- raw (serialized) messages: what the nodes actually exchange (see eha_plant.cdr) --------
_ENCODERS = {topic: cdr.Encoder(list(names), len(names), tag_len=TAG_LEN)
             for topic, names in LAYOUTS.items()}
_STATE_ENCODER = _ENCODERS[STATE] = cdr.Encoder([JOINT], 1, 1, 1, tag_len=TAG_LEN)
BLANK_TAG = '0' * TAG_LEN


def fixed_layout(topic, data):
    """(stamp [ns], values) of a sample in our exact signed layout (what the nodes publish),
    or None for any other encoding of the same message (the caller decodes it generically).
    Checks the layout only, neither the tag nor finiteness (bags: eha_analysis.bag)."""
    enc = _ENCODERS.get(topic)
    hit = enc.decode(data) if enc is not None else None
    if hit is None:
        return None
    sec, nsec, values = hit
    return sec * 1_000_000_000 + nsec, values


def run_key(text):
    """The key bytes of an ``EHA_RUN_KEY`` value (hex), or None for '' / None."""
    if not text:
        return None
    try:
        key = bytes.fromhex(text)
    except ValueError:
        raise ValueError(f'{KEY_ENV} must be hexadecimal') from None
    if not 16 <= len(key) <= 64:
        raise ValueError(f'{KEY_ENV} must be 16 to 64 bytes (32 to 128 hex digits)')
    return key


_MACS = {}


def _mac(key, topic):
    """A copy of the keyed BLAKE2b state that has absorbed the topic name (the keyed set-up
    is done once per topic and key, not once per sample)."""
    base = _MACS.get((key, topic))
    if base is None:
        base = _MACS[key, topic] = hashlib.blake2b(topic.encode(), key=key, digest_size=8)
    return base.copy()


def _tag(key, topic, enc, data):
    mac = _mac(key, topic)
    mac.update(enc.signed_part(data))
    return mac.hexdigest().encode()


def _encode(key, topic, enc, sec, nsec, *values):
    """The message, signed: tag = MAC(topic, stamp, tail), as _tag computes it from data."""
    stamp, tail = enc.parts(sec, nsec, *values)
    if key is None:
        return enc.assemble(stamp, None, tail)
    mac = _mac(key, topic)
    mac.update(stamp)
    mac.update(tail)
    return enc.assemble(stamp, mac.hexdigest().encode(), tail)


def _check(key, topic, enc, data):
    if key is not None and not hmac.compare_digest(enc.tag_of(data), _tag(key, topic, enc, data)):
        raise ForeignSample(f'sample on {topic} not signed with this run\'s key: refused')


def split_ns(t):
    ns = int(round(t * 1e9))
    return ns // 1_000_000_000, ns % 1_000_000_000


def encode_state(t, z, v, f, key=None):
    """Serialized /eha/state sample (bytes for Publisher.publish), signed with ``key``."""
    return encode_at(STATE, int(round(t * 1e9)), (z, v, f), key)


def encode_vector(topic, t, values, key=None):
    """Serialized stamped named vector for ``topic``, signed with ``key``."""
    return encode_at(topic, int(round(t * 1e9)), values, key)


def encode_at(topic, ns, values, key=None):
    """The sample of ``topic`` (``/eha/state`` included) stamped ``ns`` [ns] with ``values``
    in FIELDS[topic] order, serialized and signed: what its writer publishes."""
    sec, nsec = divmod(int(ns), 1_000_000_000)
    if topic == STATE:
        z, v, f = values
        return _encode(key, STATE, _STATE_ENCODER, sec, nsec, (float(z),), (float(v),),
                       (float(f),))
    if len(values) != len(LAYOUTS[topic]):
        raise BadMessage(f'{topic} takes {len(LAYOUTS[topic])} values, got {len(values)}')
    return _encode(key, topic, _ENCODERS[topic], sec, nsec, tuple(map(float, values)))


def _finite(ns, values, topic):
    if not all(map(math.isfinite, values)):
        raise BadMessage(f'non-finite value on {topic}')
    return ns, tuple(values)


def _decode(topic, data, key):
    """The fixed-layout (signed) path of both decoders: (ns, values), or None when the data
    is not in our exact layout (then: refused with a key, the generic decoder without)."""
    hit = fixed_layout(topic, data)
    if hit is None:
        if key is not None:
            raise ForeignSample(f'unsigned sample on {topic}: refused')
        return None
    _check(key, topic, _ENCODERS[topic], data)
    return _finite(*hit, topic)


def _generic(data):
    try:
        return cdr.decode(data)
    except ValueError as exc:
        raise BadMessage(str(exc)) from None


def decode_state(data, key=None):
    """(stamp [ns], (z, v, F)) of a serialized /eha/state; raises BadMessage (ForeignSample
    when ``key`` is given and the sample is not signed with it)."""
    out = _decode(STATE, data, key)
    if out is not None:
        return out
    sec, nsec, names, pos, vel, eff = _generic(data)
    if names != [JOINT] or len(pos) != 1 or len(vel) != 1 or len(eff) != 1:
        raise BadMessage(f'expected joint {JOINT!r} with one position, velocity and effort')
    return _finite(sec * 1_000_000_000 + nsec, (pos[0], vel[0], eff[0]), STATE)


def decode_vector(topic, data, key=None):
    """(stamp [ns], values in LAYOUTS[topic] order) of a serialized vector; BadMessage
    (ForeignSample when ``key`` is given and the sample is not signed with it)."""
    out = _decode(topic, data, key)
    if out is not None:
        return out
    sec, nsec, names, pos, _, _ = _generic(data)
    expected = LAYOUTS[topic]
    if tuple(names) != expected or len(pos) != len(expected):
        raise BadMessage(f'{topic} expects names {list(expected)} with one position each')
    return _finite(sec * 1_000_000_000 + nsec, pos, topic)


def verify(topic, data, key):
    """True if a raw sample of ``topic`` is signed with ``key`` (always True without a key)."""
    if key is None:
        return True
    enc = _ENCODERS.get(topic)
    if enc is None:
        return True
    # the tag covers the stamp and every byte after the names (counts and values); the bytes
    # between (frame_id length, names) must be ours exactly
    if (len(data) != enc.size or data[12:16] != enc._head
            or data[enc._rest_at:enc._end] != enc._rest):
        return False
    return hmac.compare_digest(enc.tag_of(data), _tag(key, topic, enc, data))
