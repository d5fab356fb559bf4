"""make_controller(name, gains, params, Ts) -> (outer, inner) for proposed, bsmcdo, dbc."""

from eha_controller.actor_critic import ActorCriticInner, InnerOutput
from eha_controller.baselines import BSMCDOInner, BSMCDOOuter, DBCInner, DBCOuter
from eha_controller.gains import ControllerGains
from eha_controller.ntsmc import ZERO_OUTER, NTSMCOuter, OuterOutput

CONTROLLERS = {
    'proposed': (NTSMCOuter, ActorCriticInner),
    'bsmcdo': (BSMCDOOuter, BSMCDOInner),
    'dbc': (DBCOuter, DBCInner),
}
# Which controllers feed the observers' estimates into their laws (the DBC has no DOs).
USES_OBSERVERS = {'proposed': True, 'bsmcdo': True, 'dbc': False}

__all__ = ['CONTROLLERS', 'USES_OBSERVERS', 'ControllerGains', 'InnerOutput', 'OuterOutput',
           'ZERO_OUTER', 'make_controller']


def make_controller(name, gains=None, params=None, Ts=1e-3):
    if name not in CONTROLLERS:
        raise ValueError(f'unknown controller {name!r} (choose from {sorted(CONTROLLERS)})')
    if params is None:
        from eha_plant.parameters import PlantParameters
        params = PlantParameters()
    gains = (gains or ControllerGains()).validate()
    outer_cls, inner_cls = CONTROLLERS[name]
    return outer_cls(gains, params, Ts), inner_cls(gains, params, Ts)
