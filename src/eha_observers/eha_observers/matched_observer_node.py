"""matched_observer_node: the matched disturbance observer, eq. (20), as a ROS 2 node.

Step k: sigma2_hat_k (matched disturbance plus the leakage bias fault) from the state y_k
and the force loop's valve command u_{k-1} (docs/architecture.md). Publishes
``/eha/observer/sigma2``.
"""

import sys

from eha_common.sampled_node import run

from eha_common import topics as node_io
from eha_observers.matched import MatchedObserver
from eha_observers.observer_node import ObserverNode, gain_spec


class MatchedObserverNode(ObserverNode):
    OBSERVER = MatchedObserver
    GAIN = 'gains.kappa2'
    GAIN_SPEC = gain_spec(GAIN, 5.5, 'Matched observer gain kappa2 [1/s] (its bandwidth, '
                          'eq. 20-21).')
    INPUT = ('command', node_io.COMMAND, 0)          # u_{k-1}
    OUTPUTS = (node_io.SIGMA2,)

    def __init__(self):
        super().__init__('matched_observer')


PARAMS = MatchedObserverNode.specs()


def main(args=None):
    return run(MatchedObserverNode, args)


if __name__ == '__main__':
    sys.exit(main())
