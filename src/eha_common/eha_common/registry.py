"""The registries next to the block table: controllers, trajectories, cases, fault types.

Pure data (no ROS, no numpy): every place that lists controllers, trajectories, cases or
fault types (the engine, the nodes' parameter choices, the CLI ``choices``, the launch file,
scoring, tables and figures) derives its list, order and labels from here.

Controllers are also pluggable: a user's package registers one through the Python entry-point
group ``eha.controllers`` (see docs/architecture.md, "Adding a controller"); the entry point
loads a :class:`ControllerEntry` (or a dict of its fields).
"""

import importlib
from dataclasses import dataclass

ENTRY_POINT_GROUP = 'eha.controllers'


def load(path):
    """The object named by 'package.module:attribute'."""
    module, _, attr = path.partition(':')
    obj = importlib.import_module(module)
    for part in attr.split('.'):
        obj = getattr(obj, part)
    return obj


@dataclass(frozen=True)
class ControllerEntry:
    """One controller: an outer (position) and an inner (force) law.

    ``outer`` and ``inner`` name classes ('module:Class') constructed as
    ``cls(gains: ControllerGains, params: PlantParameters, Ts)``, with
    ``outer.step(t, z, v, F, ref, sigma1_hat_prev) -> OuterOutput`` and
    ``inner.step(t, z, v, F, outer_prev, sigma2_hat_prev) -> InnerOutput``
    (docs/architecture.md section 3). ``uses_observers``: whether the laws receive the
    observers' estimates (False: they receive 0; the observers still run and are recorded).
    """

    name: str
    label: str
    outer: str
    inner: str
    uses_observers: bool = True
    description: str = ''

    def classes(self):
        return load(self.outer), load(self.inner)


#: built-in controllers in the order of the paper's Tables 2-3
BUILTIN_CONTROLLERS = (
    ControllerEntry('dbc', 'DBC', 'eha_controller.baselines:DBCOuter',
                    'eha_controller.baselines:DBCInner', uses_observers=False,
                    description='direct backstepping, no observers (ref. [41])'),
    ControllerEntry('bsmcdo', 'BSMCDO', 'eha_controller.baselines:BSMCDOOuter',
                    'eha_controller.baselines:BSMCDOInner',
                    description='backstepping sliding mode with both DOs (ref. [42])'),
    ControllerEntry('proposed', 'Proposed', 'eha_controller.ntsmc:NTSMCOuter',
                    'eha_controller.actor_critic:ActorCriticInner',
                    description='NTSMC position loop + actor-critic force loop (eq. 11-34)'),
)
DEFAULT_CONTROLLER = 'proposed'

_controllers = None


def _entry_points():
    from importlib.metadata import entry_points
    out = []
    for ep in entry_points(group=ENTRY_POINT_GROUP):
        obj = ep.load()
        if callable(obj) and not isinstance(obj, ControllerEntry):
            obj = obj()
        if isinstance(obj, dict):
            obj = ControllerEntry(**obj)
        if not isinstance(obj, ControllerEntry):
            raise TypeError(f'entry point {ep.name!r} of {ENTRY_POINT_GROUP} must give a '
                            f'ControllerEntry or a dict of its fields, got {type(obj).__name__}')
        out.append(obj)
    return out


def controllers():
    """{name: ControllerEntry}: the built-ins, then the plug-ins (entry points), in order."""
    global _controllers
    if _controllers is None:
        found = {c.name: c for c in BUILTIN_CONTROLLERS}
        for c in _entry_points():
            if c.name in found:
                raise ValueError(f'controller {c.name!r} is registered twice')
            found[c.name] = c
        _controllers = found
    return _controllers


def controller_names():
    return tuple(controllers())


def controller(name):
    """The ControllerEntry of ``name``; ValueError naming the choices otherwise."""
    entries = controllers()
    if name not in entries:
        raise ValueError(f'unknown controller {name!r} (choose from {", ".join(entries)})')
    return entries[name]


def label(name):
    """Display label of a controller (the name itself for an unknown one)."""
    entry = controllers().get(name)
    return entry.label if entry is not None else str(name)


#: reference trajectories (eha_controller.trajectory), in report order
TRAJECTORIES = ('vfs', 'ramp')
TRAJECTORY_LABELS = {'vfs': 'variable-frequency sine', 'ramp': 'smoothed ramp'}
DEFAULT_TRAJECTORY = 'vfs'


@dataclass(frozen=True)
class FaultType:
    """One fault type: where it acts, its parameters (name -> (default, unit, min, max)) and
    the core class ('module:Class') that gives its time profile."""

    name: str
    label: str
    acts_on: str
    profile: str
    parameters: dict
    service: str


FAULT_TYPES = {
    'leakage': FaultType(
        'leakage', 'internal leakage (eq. 5-6)', 'flow: Q_L += Cf(t) sqrt(|P_L|) sign(P_L)',
        'eha_plant.fault:LeakageFault',
        {'cf0': (3.5e-11, 'm^3/(s Pa^0.5)', 0.0, 1e-5), 'alpha': (10.0, '1/s', 1e-6, 1e6)},
        '/eha/plant/inject_fault'),
}


@dataclass(frozen=True)
class Case:
    """A scenario case: the fault it schedules (type, onset [s], parameters) or none."""

    name: str
    label: str
    fault: str | None = None
    t0: float | None = None
    fault_parameters: tuple = ()


CASES = {
    'case1': Case('case1', 'disturbances only'),
    'case2': Case('case2', 'leakage fault at 10 s', 'leakage', 10.0,
                  (('alpha', 10.0), ('cf0', 3.5e-11))),   # the paper's 3.5e-8 with P_L in MPa
    'case2-severe': Case('case2-severe', 'leakage fault at 10 s, Cf0 read in SI', 'leakage',
                         10.0, (('alpha', 10.0), ('cf0', 3.5e-8))),
}
CASE_NAMES = tuple(CASES)
DEFAULT_CASE = 'case1'

MODES = ('lockstep', 'realtime')
LAYOUTS = ('composed', 'processes')
