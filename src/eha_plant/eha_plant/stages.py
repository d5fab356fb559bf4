"""The plant's signal stages around the integrator (eq. 1-7): what happens to the valve
command before it reaches the flow (actuator) and to the true state before it is published
(sensor). Faults (``eha_plant.faults``) and realistic sensing and actuation
(``eha_plant.realism``) each contribute stages from the plant's parameter values; the plant
core (``eha_plant.block.PlantCore``) applies them in the engine and in the node alike.

A stage is a callable ``stage(t, x) -> x`` (actuator: x = u [V]; sensor: x = (z, v, F)) with
an optional ``state()`` for /eha/plant/truth. Every random stage draws from the one seeded
generator the core passes in, so the engine and the lockstep nodes see the same samples.
"""


class Pipeline:
    """Stages applied in order."""

    def __init__(self, stages=()):
        self.stages = list(stages)

    def __call__(self, t, x):
        for stage in self.stages:
            x = stage(t, x)
        return x

    def __bool__(self):
        return bool(self.stages)


def build(values, ts, rng):
    """(actuator Pipeline, sensor Pipeline) for a plant's parameter values."""
    from eha_plant import faults, realism
    actuator = [*realism.actuator_stages(values, ts, rng), *faults.actuator_stages(values, ts)]
    sensor = [*realism.sensor_stages(values, ts, rng), *faults.sensor_stages(values, ts)]
    return Pipeline(actuator), Pipeline(sensor)
