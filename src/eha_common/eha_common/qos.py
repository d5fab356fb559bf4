"""QoS profiles and message helpers of the topic contract (the thin ROS half of
:mod:`eha_common.topics`).

Control chain: reliable (no sample may be lost), keep-last ``depth``. Durability is volatile:
the start barrier (every publisher of the chain has matched every reader the block table
expects, :mod:`eha_common.blocks`, before step 0) gives what transient-local gave, at less
cost per delivery. The depth bounds the writers' history: a reliable keep-last writer drops a
sample that a reader has not acknowledged within ``depth`` newer samples; in lockstep the plant
never runs more than ``RECORDER_WINDOW`` steps ahead of the recorder's acknowledged step, so
the history never overflows (lossless by construction).
"""

from collections.abc import Sequence
from typing import Any

from builtin_interfaces.msg import Time
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState

from eha_common.topics import (
    BLANK_TAG,
    CLOCK,
    DIAGNOSTICS,
    JOINT,
    LAYOUTS,
    BadMessage,
    split_ns,
)

#: lockstep: the plant waits when it is this many steps ahead of the recorder's acknowledgement
RECORDER_WINDOW = 500


def reliable(depth: int, durability: Any = DurabilityPolicy.VOLATILE) -> QoSProfile:
    """Reliable, keep-last ``depth``."""
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=depth,
                      reliability=ReliabilityPolicy.RELIABLE, durability=durability)


#: lockstep: 4 windows of slack; realtime: a deep history would make the writers retransmit
#: to a lagging reader at the control chain's priority
CONTROL_QOS = reliable(4 * RECORDER_WINDOW)
REALTIME_CONTROL_QOS = reliable(100)
#: recorder readers: a deep queue, drained in batches
RECORDER_QOS = reliable(20000)
CLOCK_QOS = reliable(100)
#: every node's /diagnostics publisher
DIAGNOSTICS_QOS = reliable(10)


def control_qos(mode: str) -> QoSProfile:
    """QoS of the control chain for a timing mode ('lockstep' or 'realtime')."""
    return REALTIME_CONTROL_QOS if mode == 'realtime' else CONTROL_QOS


def offered_qos(topic: str, mode: str) -> QoSProfile:
    """The QoS this project's publishers of ``topic`` offer in timing mode ``mode``: what a
    bag stores as the topic's offered_qos_profiles (``ros2 bag play`` offers it again), not
    the recorder's own subscription (RECORDER_QOS)."""
    if topic == CLOCK:
        return CLOCK_QOS
    if topic == DIAGNOSTICS:
        return DIAGNOSTICS_QOS
    return control_qos(mode)


def stamp_of(t: float) -> Time:
    """builtin_interfaces/Time for a sample time t [s] (exact for t = k * 1 ms)."""
    sec, nanosec = split_ns(t)
    return Time(sec=sec, nanosec=nanosec)


def time_of(stamp: Any) -> float:
    """Sample time [s] of a builtin_interfaces/Time."""
    t: float = stamp.sec + stamp.nanosec * 1e-9
    return t


def state_msg(t: float, z: float, v: float, f: float) -> JointState:
    msg = JointState()
    msg.header.stamp = stamp_of(t)
    msg.header.frame_id = BLANK_TAG
    msg.name = [JOINT]
    msg.position = [float(z)]
    msg.velocity = [float(v)]
    msg.effort = [float(f)]
    return msg


def vector_msg(topic: str, t: float, values: Sequence[float]) -> JointState:
    """Stamped named vector for ``topic`` (layout LAYOUTS[topic])."""
    names = LAYOUTS[topic]
    if len(values) != len(names):
        raise BadMessage(f'{topic} takes {len(names)} values, got {len(values)}')
    msg = JointState()
    msg.header.stamp = stamp_of(t)
    msg.header.frame_id = BLANK_TAG
    msg.name = list(names)
    msg.position = [float(x) for x in values]
    return msg


def message_type(name: str) -> Any:
    """The message class of 'pkg/msg/Name' (the one message-type import helper)."""
    pkg, _, cls = name.split('/')
    module = __import__(f'{pkg}.msg', fromlist=[cls])
    return getattr(module, cls)
