"""matched_observer_node: the matched disturbance observer, eq. (20), as a ROS 2 node.

Step k: sigma2_hat_k (matched disturbance plus the leakage bias fault) from the state y_k
and the force loop's valve command u_{k-1} (docs/architecture.md). Publishes
``/eha/observer/sigma2``.
"""

import sys

from eha_plant.node_params import PLANT_MODEL_PARAMS, ParamSpec, plant_parameters, validator
from eha_plant.sampled_node import SampledNode, run

from eha_observers.matched import MatchedObserver
from eha_plant import node_io

PARAMS = PLANT_MODEL_PARAMS + (
    ParamSpec('gains.kappa2', 5.5, 'Matched observer gain kappa2 [1/s] (its bandwidth, '
              'eq. 20-21).', min=1e-6, max=1e5),
)


_validate = validator(lambda v: MatchedObserver(v['gains.kappa2'], plant_parameters(v),
                                             v['control_period']))


class MatchedObserverNode(SampledNode):
    INPUTS = {'command': node_io.COMMAND}
    OUTPUTS = (node_io.SIGMA2,)

    def __init__(self):
        super().__init__('matched_observer', PARAMS, validate=_validate)
        self.observer = MatchedObserver(self.params['gains.kappa2'],
                                        plant_parameters(self.params), self.ts)

    def apply_params(self, values):
        self.observer.retune(values['gains.kappa2'], plant_parameters(values))

    def compute(self, k, t, state, prev):
        _, v, f = state
        u_prev = prev['command'][0]
        return {node_io.SIGMA2: (self.observer.update(v, f, u_prev),)}


def main(args=None):
    return run(MatchedObserverNode, args)


if __name__ == '__main__':
    sys.exit(main())
