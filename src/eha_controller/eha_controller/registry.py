"""make_controller(name, gains, params, Ts) -> (outer, inner) for any registered controller
(eha_common.registry: the built-ins and the ``eha.controllers`` entry points)."""

from typing import Any

from eha_plant.parameters import PlantParameters

from eha_common import registry
from eha_controller.actor_critic import InnerOutput
from eha_controller.gains import ControllerGains
from eha_controller.ntsmc import ZERO_OUTER, OuterOutput

__all__ = ['ControllerGains', 'InnerOutput', 'OuterOutput', 'ZERO_OUTER', 'make_controller']


def make_controller(name: str, gains: ControllerGains | None = None,
                    params: PlantParameters | None = None,
                    Ts: float = 1e-3) -> tuple[Any, Any]:
    entry = registry.controller(name)
    if params is None:
        params = PlantParameters()
    gains = (gains or ControllerGains()).validate()
    outer_cls, inner_cls = entry.classes()
    return outer_cls(gains, params, Ts), inner_cls(gains, params, Ts)
