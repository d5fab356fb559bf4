"""The plant's signal stages around the integrator (eq. 1-7): what happens to the valve
command before it reaches the flow (actuator) and to the true state before it is published
(sensor). Faults (``eha_plant.faults``) and realistic sensing and actuation
(``eha_plant.actuation``, ``eha_plant.realism``) each contribute stages from the plant's
parameter values; the plant core (``eha_plant.block.PlantCore``) applies them in the engine
and in the node alike, and the jitted closed loop runs the same chains from their declared
steps (eha_bringup.kernel_source).

``CHAINS`` is the one definition of the order: per kind, the stage classes in the order they
apply (realism's, then the faults' in registry order). A stage is a callable
``stage(t, x) -> x`` (actuator: x = u [V]; sensor: x = (z, v, F)) with an optional
``state()`` for /eha/plant/truth, built by its class's ``from_values(values, ts, rng)`` (None:
off), and declares its step (``jit_step() -> eha_plant.jit.JitStep``) over the kind's signals
``SIGNALS`` (``t``: the stage's time, the plant's t at the step's start for the actuator, t_k
for the sensor), its parameters and its state (a function of one output returns the value
itself, not a tuple); its class's ``jit_off(ts)`` declares an absent
one (the same names and types). Every random stage draws from the one seeded generator the
core passes in, so the engine and the lockstep nodes see the same samples.
"""

from collections.abc import Callable, Iterable
from typing import Any, NamedTuple

import numpy as np
from eha_common.params import Values

from eha_plant import actuation, faults, realism
from eha_plant.jit import JitStep

#: a stage: ``stage(t, x) -> x`` (x: u [V] or (z, v, F))
Stage = Callable[[float, Any], Any]

#: the stage classes of each kind, in the order they apply
CHAINS: dict[str, tuple[Any, ...]] = {
    'actuator': (*actuation.ACTUATOR, *faults.stage_classes('actuator')),
    'sensor': (*realism.SENSOR, *faults.stage_classes('sensor')),
}
#: the signals a kind's stages read and return by name (the time, then what flows)
SIGNALS: dict[str, tuple[str, ...]] = {'actuator': ('t', 'u'), 'sensor': ('t', 'z', 'v', 'F')}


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


def build_chain(kind: str, values: Values, ts: float,
                rng: np.random.Generator | None) -> Pipeline:
    """The Pipeline of ``kind`` ('actuator' or 'sensor') for a plant's parameter values."""
    built = (cls.from_values(values, ts, rng) for cls in CHAINS[kind])
    return Pipeline(s for s in built if s is not None)


def build(values: Values, ts: float, rng: np.random.Generator) -> tuple[Pipeline, Pipeline]:
    """(actuator Pipeline, sensor Pipeline) for a plant's parameter values."""
    return build_chain('actuator', values, ts, rng), build_chain('sensor', values, ts, rng)


class StageStep(NamedTuple):
    """One class of a chain as the jitted closed loop runs it: whether the plant has the
    stage (an absent one is skipped) and its declared step (the stage's own, else the
    class's ``jit_off``)."""

    present: bool
    step: JitStep


def jit_steps(kind: str, pipeline: Pipeline | None, ts: float) -> tuple[StageStep, ...]:
    """The chain of ``kind`` as declared steps, one per class of ``CHAINS[kind]`` in order,
    from the stages of ``pipeline`` (None: every stage absent)."""
    have = {type(s): s for s in (pipeline.stages if pipeline is not None else ())}
    unknown = [type(s).__name__ for s in have.values() if type(s) not in CHAINS[kind]]
    if unknown:
        raise ValueError(f'the {kind} stages {unknown} are not in eha_plant.stages.CHAINS')
    return tuple(StageStep(True, have[cls].jit_step()) if cls in have
                 else StageStep(False, cls.jit_off(ts)) for cls in CHAINS[kind])
