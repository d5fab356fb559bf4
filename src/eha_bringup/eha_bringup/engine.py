"""In-process closed loop derived from the block table (eha_common.blocks): exactly the
sampled data flow of docs/architecture.md section 2, with the same cores the nodes call.

At sample k (t_k = k Ts, k = 0 .. N-1, N = round(duration / Ts)):
    outputs of the plant at t_k          (its ``sample``: y_k, truth_k)
    every downstream block's step k      (its ``compute`` from y_k and the outputs of k-1)
    plant.advance(u_k)                   (the force loop's command of step k)
Values of step -1 are zeros. Each block's parameter values come from the same sections as
the nodes' YAML files (eha_bringup.system), so a controller that does not use the observers
receives 0 estimates here exactly as in the nodes (its core applies ``uses_observers``).
"""

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import numpy.typing as npt
from eha_analysis.metrics import tracking_metrics
from eha_common.registry import controller as controller_entry
from eha_controller.gains import ControllerGains
from eha_plant.parameters import PlantParameters

from eha_bringup import system
from eha_common import blocks
from eha_common import topics as T

#: recorded per sample: t and every named value of every sampled topic
FIELDS = ('t',) + tuple(name for topic in T.SAMPLED_TOPICS for name in T.FIELDS[topic])


@dataclass
class SimResult:
    controller: str
    scenario: Any
    data: dict[str, Any] = field(default_factory=dict)

    def __getattr__(self, name: str) -> Any:
        data = self.__dict__.get('data', {})
        if name in data:
            return data[name]
        raise AttributeError(name)

    @property
    def e(self) -> npt.NDArray[np.float64]:
        """Tracking error of the true position (the measured one may carry sensor noise)."""
        return self.data['z_true'] - self.data['z_d']

    def metrics(self) -> dict[str, Any]:
        return tracking_metrics(self.data['t'], self.e, self.scenario.t_fault)


def block_values(controller: str, scenario: Any, gains: ControllerGains | None = None,
                 params: PlantParameters | None = None, duration: float | None = None,
                 sections: tuple[dict[str, Any], ...] = ()) -> dict[str, dict[str, Any]]:
    """{block name: parameter values} for one run, as the nodes would resolve them
    (``sections``: further section sets applied last, e.g. system.profile_sections)."""
    sections = (system.plant_sections(params, scenario.Ts), system.gains_sections(gains),
                system.scenario_sections(scenario), system.run_sections(controller),
                *sections)
    values = {b.name: system.resolve(b, *sections) for b in blocks.BLOCKS}
    if duration is not None:
        values['plant']['duration'] = float(duration)
    return values


def prepare(controller: str, scenario: Any, gains: ControllerGains | None = None,
            duration: float | None = None, params: PlantParameters | None = None,
            sections: tuple[dict[str, Any], ...] = ()
            ) -> tuple[int, float, dict[str, dict[str, Any]]]:
    """(n samples, Ts, {block: values}) of one run, validated (ValueError otherwise)."""
    scenario.validate()
    controller_entry(controller)
    gains = (gains or ControllerGains()).validate()
    params = (params or PlantParameters()).validate()
    if duration is not None:
        duration = float(duration)
        if not math.isfinite(duration) or duration <= 0.0:
            raise ValueError(f'duration must be finite and > 0, got {duration!r}')
    else:
        duration = scenario.duration
    Ts = scenario.Ts
    n = int(round(duration / Ts))
    return n, Ts, block_values(controller, scenario, gains, params, duration, sections)


def run_in_process(controller: str, scenario: Any, gains: ControllerGains | None = None,
                   duration: float | None = None, params: PlantParameters | None = None,
                   sections: tuple[dict[str, Any], ...] = ()) -> SimResult:
    """Every value of every sampled topic of one run (the reference the ROS system is tested
    against; eha_bringup.jit_engine is the fast path for metrics)."""
    n, Ts, values = prepare(controller, scenario, gains, duration, params, sections)
    plant = blocks.PLANT.make_core(values['plant'], Ts)
    down = [(b, b.make_core(values[b.name], Ts), tuple(i for i in b.inputs if i.lag == 1))
            for b in blocks.DOWNSTREAM]
    zeros = {t: (0.0,) * len(T.FIELDS[t]) for t in T.SAMPLED_TOPICS}
    last = dict(zeros)
    rec = {name: np.empty(n) for name in FIELDS}
    columns = [(topic, i, rec[name]) for topic in T.SAMPLED_TOPICS
               for i, name in enumerate(T.FIELDS[topic])]
    t_col = rec['t']
    for k in range(n):
        t = k * Ts
        current = plant.sample(k, t)
        state = current[T.STATE]
        for _b, core, lagged in down:
            current.update(core.compute(k, t, state, {i.name: last[i.topic] for i in lagged}))
        t_col[k] = t
        for topic, i, col in columns:
            col[k] = current[topic][i]
        plant.advance(current[T.COMMAND][0])
        last = current
    return SimResult(controller, scenario, rec)
