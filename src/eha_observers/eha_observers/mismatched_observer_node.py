"""mismatched_observer_node: the mismatched disturbance observer, eq. (13), as a ROS 2 node.

Step k: sigma1_hat_k from the state y_k and the position loop's sliding variable s_{k-1}
(the observer's chi1 integrates with the inputs of step k-1, docs/architecture.md). Publishes
``/eha/observer/sigma1``.
"""

import sys

from eha_common.sampled_node import run

from eha_common import topics as node_io
from eha_observers.mismatched import MismatchedObserver
from eha_observers.observer_node import ObserverNode, gain_spec


class MismatchedObserverNode(ObserverNode):
    OBSERVER = MismatchedObserver
    GAIN = 'gains.kappa1'
    GAIN_SPEC = gain_spec(GAIN, 60.0, 'Mismatched observer gain kappa1 [1/s] (its bandwidth, '
                          'eq. 13-14).')
    INPUT = ('desired', node_io.DESIRED_FORCE, 2)    # s_{k-1}
    OUTPUTS = (node_io.SIGMA1,)

    def __init__(self):
        super().__init__('mismatched_observer')


PARAMS = MismatchedObserverNode.specs()


def main(args=None):
    return run(MismatchedObserverNode, args)


if __name__ == '__main__':
    sys.exit(main())
