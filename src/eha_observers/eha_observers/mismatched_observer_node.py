"""mismatched_observer_node: the mismatched disturbance observer, eq. (13), as a ROS 2 node.

Step k: sigma1_hat_k from the state y_k and the position loop's sliding variable s_{k-1}
(the observer's chi1 integrates with the inputs of step k-1, docs/architecture.md). Publishes
``/eha/observer/sigma1``.
"""

import sys

from eha_plant.node_params import PLANT_MODEL_PARAMS, ParamSpec, plant_parameters, validator
from eha_plant.sampled_node import SampledNode, run

from eha_observers.mismatched import MismatchedObserver
from eha_plant import node_io

PARAMS = PLANT_MODEL_PARAMS + (
    ParamSpec('gains.kappa1', 60.0, 'Mismatched observer gain kappa1 [1/s] (its bandwidth, '
              'eq. 13-14).', min=1e-6, max=1e5),
)


_validate = validator(lambda v: MismatchedObserver(v['gains.kappa1'], plant_parameters(v),
                                             v['control_period']))


class MismatchedObserverNode(SampledNode):
    INPUTS = {'desired': node_io.DESIRED_FORCE}
    OUTPUTS = (node_io.SIGMA1,)

    def __init__(self):
        super().__init__('mismatched_observer', PARAMS, validate=_validate)
        self.observer = MismatchedObserver(self.params['gains.kappa1'],
                                           plant_parameters(self.params), self.ts)

    def apply_params(self, values):
        self.observer.retune(values['gains.kappa1'], plant_parameters(values))

    def compute(self, k, t, state, prev):
        _, v, f = state
        s_prev = prev['desired'][2]
        return {node_io.SIGMA1: (self.observer.update(v, f, s_prev),)}


def main(args=None):
    return run(MismatchedObserverNode, args)


if __name__ == '__main__':
    sys.exit(main())
