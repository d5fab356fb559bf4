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
import struct
from collections.abc import Callable, Sequence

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

# Named-vector layouts: topic -> quantity names (units in docs/architecture.md section 6).
LAYOUTS = {
    REFERENCE: ('z_d', 'z_d_dot', 'z_d_ddot', 'z_d_dddot'),
    # then fault_code (the bits of the fault types acting, eha_common.registry.FAULT_TYPES)
    # and the truth fields of every staged fault type (docs/faults.md), then end_stop: +1 at
    # the extended end stop, -1 at the retracted one, 0 free (bench profile, docs/bench.md)
    TRUTH: ('sigma1', 'sigma2', 'cf', 'p_l', 'fault_active', 'z_true', 'v_true', 'F_true',
            'fault_code', *registry.staged_truth_fields(), 'end_stop'),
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
BLANK_TAG = '0' * TAG_LEN


def fixed_layout(topic: str, data: bytes) -> tuple[int, tuple[float, ...]] | None:
    """(stamp [ns], values) of a sample in our exact signed layout (what the nodes publish),
    or None for any other encoding of the same message (the caller decodes it generically).
    Checks the layout only, neither the tag nor finiteness (bags: eha_analysis.bag)."""
    enc = _CODECS.get(topic)
    hit = enc.decode(data) if enc is not None else None
    if hit is None:
        return None
    sec, nsec, values = hit
    return sec * 1_000_000_000 + nsec, values


def run_key(text: str | None) -> bytes | None:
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


class _Codec(cdr.Encoder):
    """The signed fixed layout of one topic, encoded and decoded in one call each: every
    node runs these for every sample it takes and publishes, so the checks, the MAC and the
    packing are one function each, not a chain of helpers (measured: on two cores shared by
    seven processes the node code runs several times slower than warm, per call made).

    The tag is MAC(topic, stamp, tail): a keyed BLAKE2b state that has absorbed the topic
    name (set up once per key) is copied and fed the stamp and the bytes after the names."""

    def __init__(self, topic: str, names: list[str], n_position: int, n_velocity: int = 0,
                 n_effort: int = 0) -> None:
        super().__init__(names, n_position, n_velocity, n_effort, tag_len=TAG_LEN)
        self.topic = topic
        self._bases: dict[bytes, hashlib.blake2b] = {}
        self._n = n_position + n_velocity + n_effort
        pack = self._tail.pack
        self._tail_of: Callable[[Sequence[float]], bytes]
        if (n_velocity, n_effort) == (0, 0):
            self._tail_of = lambda v: pack(n_position, *v, 0, 0)
        else:                      # /eha/state: one position, velocity and effort
            self._tail_of = lambda v: pack(1, v[0], 1, v[1], 1, v[2])

    def _base(self, key: bytes) -> hashlib.blake2b:
        base = self._bases.get(key)
        if base is None:
            base = self._bases[key] = hashlib.blake2b(self.topic.encode(), key=key,
                                                      digest_size=8)
        return base

    def pack(self, ns: int, values: Sequence[float], key: bytes | None) -> bytes:
        """The sample stamped ``ns`` [ns] with ``values`` (FIELDS order), signed with
        ``key`` (None: the blank tag)."""
        if len(values) != self._n:
            raise BadMessage(f'{self.topic} takes {self._n} values, got {len(values)}')
        stamp = cdr.STAMP.pack(*divmod(int(ns), 1_000_000_000))
        try:
            tail = self._tail_of(values)
        except (struct.error, TypeError) as exc:
            raise BadMessage(f'{self.topic}: {exc}') from None
        if key is None:
            tag = self._blank
        else:
            mac = self._base(key).copy()
            mac.update(stamp)
            mac.update(tail)
            tag = mac.hexdigest().encode()
        return b''.join((cdr.ENCAP, stamp, self._head, tag, self._rest, tail))

    def unpack(self, data: bytes, key: bytes | None) -> tuple[int, tuple[float, ...]] | None:
        """(stamp [ns], values) of a sample in this exact layout, checked (the tag with
        ``key``, finiteness); None for another layout (ForeignSample with a key)."""
        hit = self.decode(data)
        if hit is None:
            if key is not None:
                raise ForeignSample(f'unsigned sample on {self.topic}: refused')
            return None
        if key is not None and not self._signed(data, key):
            raise ForeignSample(f'sample on {self.topic} not signed with this run\'s key: '
                                f'refused')
        sec, nsec, values = hit
        if not all(map(math.isfinite, values)):
            raise BadMessage(f'non-finite value on {self.topic}')
        return sec * 1_000_000_000 + nsec, values

    def _signed(self, data: bytes, key: bytes) -> bool:
        mac = self._base(key).copy()
        mac.update(data[4:12])
        mac.update(data[self._end:])
        return hmac.compare_digest(data[self._tag_at:self._rest_at], mac.hexdigest().encode())

    def verify(self, data: bytes, key: bytes) -> bool:
        """True if ``data`` is in this layout and signed with ``key`` (the tag covers the
        stamp, counts and values; ``framed`` checks the rest, as ``decode`` does)."""
        return self.framed(data) and self._signed(data, key)


_CODECS = {topic: _Codec(topic, list(names), len(names)) for topic, names in LAYOUTS.items()}
_CODECS[STATE] = _Codec(STATE, [JOINT], 1, 1, 1)


def split_ns(t: float) -> tuple[int, int]:
    ns = int(round(t * 1e9))
    return ns // 1_000_000_000, ns % 1_000_000_000


def encode_state(t: float, z: float, v: float, f: float, key: bytes | None = None) -> bytes:
    """Serialized /eha/state sample (bytes for Publisher.publish), signed with ``key``."""
    return _CODECS[STATE].pack(int(round(t * 1e9)), (z, v, f), key)


def encode_vector(topic: str, t: float, values: Sequence[float],
                  key: bytes | None = None) -> bytes:
    """Serialized stamped named vector for ``topic``, signed with ``key``."""
    return encode_at(topic, int(round(t * 1e9)), values, key)


def encode_at(topic: str, ns: int, values: Sequence[float], key: bytes | None = None) -> bytes:
    """The sample of ``topic`` (``/eha/state`` included) stamped ``ns`` [ns] with ``values``
    in FIELDS[topic] order, serialized and signed: what its writer publishes."""
    return _CODECS[topic].pack(ns, values, key)


def codec(topic: str) -> _Codec:
    """The signed fixed layout of ``topic``: ``pack(ns, values, key)`` as :func:`encode_at`,
    ``unpack(data, key)`` as the fixed-layout half of :func:`decode_vector` (None for any
    other layout), ``verify(data, key)``."""
    return _CODECS[topic]


def _finite(ns: int, values: Sequence[float], topic: str) -> tuple[int, tuple[float, ...]]:
    if not all(map(math.isfinite, values)):
        raise BadMessage(f'non-finite value on {topic}')
    return ns, tuple(values)


def _generic(data: bytes) -> tuple[int, int, list[str], tuple[float, ...], tuple[float, ...],
                                   tuple[float, ...]]:
    try:
        return cdr.decode(data)
    except ValueError as exc:
        raise BadMessage(str(exc)) from None


def decode_state(data: bytes, key: bytes | None = None) -> tuple[int, tuple[float, ...]]:
    """(stamp [ns], (z, v, F)) of a serialized /eha/state; raises BadMessage (ForeignSample
    when ``key`` is given and the sample is not signed with it)."""
    out = _CODECS[STATE].unpack(data, key)
    if out is not None:
        return out
    sec, nsec, names, pos, vel, eff = _generic(data)
    if names != [JOINT] or len(pos) != 1 or len(vel) != 1 or len(eff) != 1:
        raise BadMessage(f'expected joint {JOINT!r} with one position, velocity and effort')
    return _finite(sec * 1_000_000_000 + nsec, (pos[0], vel[0], eff[0]), STATE)


def decode_vector(topic: str, data: bytes,
                  key: bytes | None = None) -> tuple[int, tuple[float, ...]]:
    """(stamp [ns], values in LAYOUTS[topic] order) of a serialized vector; BadMessage
    (ForeignSample when ``key`` is given and the sample is not signed with it)."""
    out = _CODECS[topic].unpack(data, key)
    if out is not None:
        return out
    sec, nsec, names, pos, _, _ = _generic(data)
    expected = LAYOUTS[topic]
    if tuple(names) != expected or len(pos) != len(expected):
        raise BadMessage(f'{topic} expects names {list(expected)} with one position each')
    return _finite(sec * 1_000_000_000 + nsec, pos, topic)


def verify(topic: str, data: bytes, key: bytes | None) -> bool:
    """True if a raw sample of ``topic`` is signed with ``key`` (always True without a key)."""
    if key is None or topic not in _CODECS:
        return True
    return _CODECS[topic].verify(data, key)
