"""position_loop_node: the outer (position) loop as a ROS 2 node.

Owns the reference trajectory. Step k: r_k = z_d(t_k) and its derivatives, then the
desired force alpha2_k (NTSMC eq. 11/15 for ``proposed``, the outer halves of DBC and
BSMCDO otherwise) from y_k, r_k and sigma1_hat_{k-1}. Publishes ``/eha/reference`` and
``/eha/position_loop/desired_force`` (alpha2, alpha2_dot, s, e1).
"""

import sys

from eha_common.params import ParamSpec
from eha_common.ros_params import validator
from eha_common.sampled_node import SampledNode, run
from eha_plant.model_params import PLANT_MODEL_PARAMS, plant_parameters

from eha_common import topics as node_io
from eha_controller.gain_params import gain_specs, gains_from
from eha_controller.registry import CONTROLLERS, make_controller
from eha_controller.trajectory import TRAJECTORIES, make_trajectory

LOOP_PARAMS = PLANT_MODEL_PARAMS + gain_specs() + (
    ParamSpec('controller', 'proposed', 'Controller: proposed (NTSMC + actor-critic), bsmcdo or '
              'dbc (Section 4.1).', choices=tuple(CONTROLLERS), read_only=True),
)
PARAMS = LOOP_PARAMS + (
    ParamSpec('trajectory', 'vfs', 'Reference trajectory (Section 4.1).',
              choices=tuple(TRAJECTORIES), read_only=True),
)


validate_loop = validator(lambda v: make_controller(v['controller'], gains_from(v),
                                                    plant_parameters(v), v['control_period']))


class PositionLoopNode(SampledNode):
    INPUTS = {'sigma1': node_io.SIGMA1}
    OUTPUTS = (node_io.REFERENCE, node_io.DESIRED_FORCE)

    def __init__(self):
        super().__init__('position_loop', PARAMS, validate=validate_loop)
        p = self.params
        self.trajectory = make_trajectory(p['trajectory'])
        self.outer, _ = make_controller(p['controller'], gains_from(p), plant_parameters(p),
                                        self.ts)

    def apply_params(self, values):
        # the core reads .gains and .params at every step: the change applies at the next
        self.outer.gains = gains_from(values)
        self.outer.params = plant_parameters(values)

    def compute(self, k, t, state, prev):
        z, v, f = state
        ref = self.trajectory(t)
        out = self.outer.step(t, z, v, f, ref, prev['sigma1'][0])
        return {node_io.REFERENCE: tuple(ref),
                node_io.DESIRED_FORCE: (out.alpha2, out.alpha2_dot, out.s, out.e1)}


def main(args=None):
    return run(PositionLoopNode, args)


if __name__ == '__main__':
    sys.exit(main())
