"""A foreign writer for the guard tests: answers every /eha/state with its own command
(u = 10 V, stamped for the same step), unsigned, on the control chain's QoS, like an
attacker on the same domain would. Runs until killed."""

import sys

import rclpy
from sensor_msgs.msg import JointState

from eha_common import qos
from eha_common import topics as T


def main():
    topic = sys.argv[1] if len(sys.argv) > 1 else T.COMMAND
    rclpy.init()
    node = rclpy.create_node('intruder')
    profile = qos.control_qos('lockstep')
    pub = node.create_publisher(JointState, topic, profile)

    def on_state(data):
        if data[16:16 + T.TAG_LEN] == T.BLANK_TAG.encode():
            return                             # its own (unsigned) states: no storm
        ns, _ = T.decode_state(data)          # no key: reads the stamp only
        t = ns * 1e-9
        if topic == T.COMMAND:
            pub.publish(T.encode_vector(T.COMMAND, t, (10.0, 0.0, 0.0, 0.0)))
        else:                                  # a state 2 steps ahead
            pub.publish(T.encode_state(t + 0.002, 1e3, 0.0, 0.0))
    node.create_subscription(JointState, T.STATE, on_state, profile, raw=True)
    try:
        rclpy.spin(node)
    except (KeyboardInterrupt, rclpy.executors.ExternalShutdownException):
        pass


if __name__ == '__main__':
    main()
