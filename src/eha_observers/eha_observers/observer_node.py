"""Shell shared by the two observer nodes: one gain parameter, one extra input, one output.

Step k: the estimate of step k from the state y_k and the input of step k-1
(docs/architecture.md section 2), published stamped t_k.
"""

from eha_common.params import ParamSpec
from eha_common.ros_params import validator
from eha_common.sampled_node import SampledNode
from eha_plant.model_params import PLANT_MODEL_PARAMS, plant_parameters


class ObserverNode(SampledNode):
    """Subclasses set OBSERVER (the core class), GAIN (parameter name), GAIN_SPEC, INPUT
    (name, topic, index of the value in the topic's layout) and OUTPUTS (one topic)."""

    OBSERVER = None
    GAIN = ''
    GAIN_SPEC = None
    INPUT = ('', '', 0)

    @classmethod
    def specs(cls):
        return PLANT_MODEL_PARAMS + (cls.GAIN_SPEC,)

    def __init__(self, node_name):
        name, topic, _ = self.INPUT
        self.INPUTS = {name: topic}
        build = validator(lambda v: self.OBSERVER(v[self.GAIN], plant_parameters(v),
                                                  v['control_period']))
        super().__init__(node_name, self.specs(), validate=build)
        self.observer = self.OBSERVER(self.params[self.GAIN], plant_parameters(self.params),
                                      self.ts)

    def apply_params(self, values):
        self.observer.retune(values[self.GAIN], plant_parameters(values))

    def compute(self, k, t, state, prev):
        _, v, f = state
        name, _, index = self.INPUT
        return {self.OUTPUTS[0]: (self.observer.update(v, f, prev[name][index]),)}


def gain_spec(name, default, description):
    return ParamSpec(name, default, description, min=1e-6, max=1e5)
