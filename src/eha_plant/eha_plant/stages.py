"""The plant's signal stages around the integrator (eq. 1-7): what happens to the valve
command before it reaches the flow (actuator) and to the true state before it is published
(sensor). Faults (``eha_plant.faults``) and realistic sensing and actuation
(``eha_plant.realism``) each contribute stages from the plant's parameter values; the plant
core (``eha_plant.block.PlantCore``) applies them in the engine and in the node alike.

A stage is a callable ``stage(t, x) -> x`` (actuator: x = u [V]; sensor: x = (z, v, F)) with
an optional ``state()`` for /eha/plant/truth. Every random stage draws from the one seeded
generator the core passes in, so the engine and the lockstep nodes see the same samples.
"""

from collections.abc import Callable, Iterable
from typing import Any

import numpy as np
from eha_common.params import Values

#: a stage: ``stage(t, x) -> x`` (x: u [V] or (z, v, F))
Stage = Callable[[float, Any], Any]


class Pipeline:
    """Stages applied in order."""

    def __init__(self, stages: Iterable[Stage] = ()) -> None:
        self.stages: list[Any] = list(stages)

    def __call__(self, t: float, x: Any) -> Any:
        for stage in self.stages:
            x = stage(t, x)
        return x

    def __bool__(self) -> bool:
        return bool(self.stages)


def build(values: Values, ts: float, rng: np.random.Generator) -> tuple[Pipeline, Pipeline]:
    """(actuator Pipeline, sensor Pipeline) for a plant's parameter values."""
    from eha_plant import faults, realism
    actuator = [*realism.actuator_stages(values, ts, rng), *faults.actuator_stages(values, ts)]
    sensor = [*realism.sensor_stages(values, ts, rng), *faults.sensor_stages(values, ts)]
    return Pipeline(actuator), Pipeline(sensor)
