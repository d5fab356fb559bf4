"""The two loop blocks of the block table (eha_common.blocks): cores and parameter rows.

Position loop, step k: r_k = z_d(t_k) and its derivatives, then the desired force alpha2_k
(NTSMC eq. 11/15 for ``proposed``, the outer halves of DBC and BSMCDO otherwise) from y_k, r_k
and sigma1_hat_{k-1}. Force loop, step k: the valve command u_k (actor-critic eq. 31-34 for
``proposed``, the inner halves of the baselines otherwise) from y_k, the position loop's
output of step k-1 and sigma2_hat_{k-1}, saturated at +-gains.u_max. A controller that does
not use the observers (registry ``uses_observers``) receives 0 estimates, in the engine and
in the nodes alike (both call these cores).
"""

from functools import partial
from typing import Any

from eha_common.params import COMMON_PARAMS, ParamSpec
from eha_plant.jit import JitStep
from eha_plant.model_params import PLANT_MODEL_PARAMS, plant_parameters

from eha_common import registry
from eha_common import topics as T
from eha_controller.gain_params import gain_specs, gains_from
from eha_controller.ntsmc import OuterOutput
from eha_controller.trajectory import make_trajectory, reference_table

_CONTROLLER = ParamSpec(
    'controller', registry.DEFAULT_CONTROLLER,
    'Controller: ' + ', '.join(f'{c.name} ({c.label})' for c in registry.controllers().values())
    + '.', choices=registry.controller_names(), read_only=True)

POSITION_LOOP_PARAMS = COMMON_PARAMS + PLANT_MODEL_PARAMS + gain_specs('position_loop') + (
    _CONTROLLER,
    ParamSpec('trajectory', registry.DEFAULT_TRAJECTORY, 'Reference trajectory (Section 4.1).',
              choices=registry.TRAJECTORIES, read_only=True),
)
FORCE_LOOP_PARAMS = COMMON_PARAMS + PLANT_MODEL_PARAMS + gain_specs('force_loop') + (
    _CONTROLLER,)


class _LoopCore:
    HALF = 0                      # 0: outer, 1: inner

    law: Any                      # the controller's half (eha_common.registry)

    def __init__(self, values: dict[str, Any], ts: float) -> None:
        entry = registry.controller(values['controller'])
        self.ts = float(ts)
        self.uses_observers = entry.uses_observers
        self.law = entry.classes()[self.HALF](gains_from(values), plant_parameters(values), ts)

    def apply(self, values: dict[str, Any]) -> None:
        # the laws read .gains and .params at every step: the change applies at the next
        self.law.gains = gains_from(values)
        self.law.params = plant_parameters(values)

    def _estimate(self, values: tuple[float, ...]) -> float:
        return values[0] if self.uses_observers else 0.0

    def _jit_law(self, estimate: str) -> JitStep | None:
        """The law's jitted step (its ``jit_law()``: eha_plant.jit.JitStep; None without
        one), with 0 for the ``estimate`` where the controller does not use the observers
        (a parameter shadows the signal of its name), as ``_estimate`` gives the law."""
        declare = getattr(self.law, 'jit_law', None)
        if declare is None:
            return None
        step: JitStep = declare()
        return step if self.uses_observers else step.with_params(**{estimate: 0.0})


class PositionLoopCore(_LoopCore):
    HALF = 0

    def __init__(self, values: dict[str, Any], ts: float) -> None:
        super().__init__(values, ts)
        self.trajectory = make_trajectory(values['trajectory'])

    def compute(self, k: int, t: float, state: tuple[float, float, float],
                prev: dict[str, tuple[float, ...]]) -> dict[str, tuple[float, ...]]:
        z, v, f = state
        ref = self.trajectory(t)
        out = self.law.step(t, z, v, f, ref, self._estimate(prev['sigma1']))
        return {T.REFERENCE: tuple(ref),
                T.DESIRED_FORCE: (out.alpha2, out.alpha2_dot, out.s, out.e1)}

    def jit_step(self) -> JitStep | None:
        """The law's jitted step; the reference (its /eha/reference) computed up front."""
        step = self._jit_law(T.FIELDS[T.SIGMA1][0])
        if step is None:
            return None
        return step.with_table(T.REFERENCE, partial(reference_table, self.trajectory.name,
                                                    ts=self.ts))


class ForceLoopCore(_LoopCore):
    HALF = 1

    def safe(self, k: int, t: float,
             state: tuple[float, float, float]) -> dict[str, tuple[float, ...]]:
        """The safe output when an input is stale (real time): valve closed."""
        return {T.COMMAND: (0.0, 0.0, 0.0, 0.0)}

    def compute(self, k: int, t: float, state: tuple[float, float, float],
                prev: dict[str, tuple[float, ...]]) -> dict[str, tuple[float, ...]]:
        z, v, f = state
        out = self.law.step(t, z, v, f, OuterOutput(*prev['desired']),
                            self._estimate(prev['sigma2']))
        return {T.COMMAND: (out.u, out.e3, out.wa_norm, out.wc_norm)}

    def jit_step(self) -> JitStep | None:
        return self._jit_law(T.FIELDS[T.SIGMA2][0])
