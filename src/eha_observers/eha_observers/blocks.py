"""The two observer blocks of the block table (eha_common.blocks): cores and parameter rows.

Step k: the estimate of step k from the state y_k and the input of step k-1
(docs/architecture.md section 2): the mismatched DO (eq. 13) takes s_{k-1} of the position
loop, the matched DO (eq. 20) the valve command u_{k-1}.
"""

from typing import Any

from eha_common.params import COMMON_PARAMS
from eha_plant.jit import JitStep
from eha_plant.model_params import PLANT_MODEL_PARAMS, plant_parameters

from eha_common import topics as T
from eha_observers.gains import gain_specs
from eha_observers.matched import MatchedObserver
from eha_observers.mismatched import MismatchedObserver
from eha_observers.zoh_observer import ZOHObserver

MISMATCHED_PARAMS = COMMON_PARAMS + PLANT_MODEL_PARAMS + gain_specs('mismatched_observer')
MATCHED_PARAMS = COMMON_PARAMS + PLANT_MODEL_PARAMS + gain_specs('matched_observer')


class _ObserverCore:
    OBSERVER: type[ZOHObserver] = ZOHObserver
    GAIN = ''
    INPUT = ('', 0)               # (input name, index of the value in its layout)
    OUTPUT = ''

    def __init__(self, values: dict[str, Any], ts: float) -> None:
        self.observer = self.OBSERVER(values[self.GAIN], plant_parameters(values), ts)

    def apply(self, values: dict[str, Any]) -> None:
        self.observer.retune(values[self.GAIN], plant_parameters(values))

    def compute(self, k: int, t: float, state: tuple[float, float, float],
                prev: dict[str, tuple[float, ...]]) -> dict[str, tuple[float, ...]]:
        _, v, f = state
        name, index = self.INPUT
        return {self.OUTPUT: (self.observer.update(v, f, prev[name][index]),)}

    def jit_step(self) -> JitStep:
        """The observer's update as the jitted closed loop calls it (its state now)."""
        return self.observer.jit_step(T.FIELDS[self.OUTPUT][0])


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
