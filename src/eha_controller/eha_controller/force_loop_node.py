"""force_loop_node: the inner (force) loop as a ROS 2 node.

Step k: the valve command u_k (actor-critic eq. 31-34 for ``proposed``, the inner halves of
DBC and BSMCDO otherwise) from y_k, the position loop's output of step k-1 and
sigma2_hat_{k-1}, saturated at +-gains.u_max. Publishes ``/eha/force_loop/command``
(u, e3, wa_norm, wc_norm): the only message the plant waits for.
"""

import sys

from eha_common.sampled_node import SampledNode, run
from eha_plant.model_params import plant_parameters

from eha_common import topics as node_io
from eha_controller.gain_params import gains_from
from eha_controller.position_loop_node import LOOP_PARAMS, validate_loop
from eha_controller.registry import OuterOutput, make_controller


class ForceLoopNode(SampledNode):
    INPUTS = {'desired': node_io.DESIRED_FORCE, 'sigma2': node_io.SIGMA2}
    OUTPUTS = (node_io.COMMAND,)

    def __init__(self):
        super().__init__('force_loop', LOOP_PARAMS, validate=validate_loop)
        p = self.params
        _, self.inner = make_controller(p['controller'], gains_from(p), plant_parameters(p),
                                        self.ts)

    def apply_params(self, values):
        # the core reads .gains and .params at every step: the change applies at the next
        self.inner.gains = gains_from(values)
        self.inner.params = plant_parameters(values)

    def compute(self, k, t, state, prev):
        z, v, f = state
        out = self.inner.step(t, z, v, f, OuterOutput(*prev['desired']), prev['sigma2'][0])
        return {node_io.COMMAND: (out.u, out.e3, out.wa_norm, out.wc_norm)}


def main(args=None):
    return run(ForceLoopNode, args)


if __name__ == '__main__':
    sys.exit(main())
