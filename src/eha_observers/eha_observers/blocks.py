"""The two observer blocks of the block table (eha_common.blocks): cores and parameter rows.

Step k: the estimate of step k from the state y_k and the input of step k-1
(docs/architecture.md section 2): the mismatched DO (eq. 13) takes s_{k-1} of the position
loop, the matched DO (eq. 20) the valve command u_{k-1}.
"""

from eha_common.params import COMMON_PARAMS
from eha_plant.model_params import PLANT_MODEL_PARAMS, plant_parameters

from eha_common import topics as T
from eha_observers.gains import gain_specs
from eha_observers.matched import MatchedObserver
from eha_observers.mismatched import MismatchedObserver

MISMATCHED_PARAMS = COMMON_PARAMS + PLANT_MODEL_PARAMS + gain_specs('mismatched_observer')
MATCHED_PARAMS = COMMON_PARAMS + PLANT_MODEL_PARAMS + gain_specs('matched_observer')


class _ObserverCore:
    OBSERVER = None
    GAIN = ''
    INPUT = ('', 0)               # (input name, index of the value in its layout)
    OUTPUT = ''

    def __init__(self, values, ts):
        self.observer = self.OBSERVER(values[self.GAIN], plant_parameters(values), ts)

    def apply(self, values):
        self.observer.retune(values[self.GAIN], plant_parameters(values))

    def compute(self, k, t, state, prev):
        _, v, f = state
        name, index = self.INPUT
        return {self.OUTPUT: (self.observer.update(v, f, prev[name][index]),)}


class MismatchedObserverCore(_ObserverCore):
    OBSERVER = MismatchedObserver
    GAIN = 'gains.kappa1'
    INPUT = ('desired', T.LAYOUTS[T.DESIRED_FORCE].index('s'))      # s_{k-1}
    OUTPUT = T.SIGMA1


class MatchedObserverCore(_ObserverCore):
    OBSERVER = MatchedObserver
    GAIN = 'gains.kappa2'
    INPUT = ('command', T.LAYOUTS[T.COMMAND].index('u'))            # u_{k-1}
    OUTPUT = T.SIGMA2
