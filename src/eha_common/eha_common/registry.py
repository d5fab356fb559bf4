"""The registries next to the block table: controllers, trajectories, cases, fault types.

Pure data (no ROS, no numpy): every place that lists controllers, trajectories, cases or
fault types (the engine, the nodes' parameter choices, the CLI ``choices``, the launch file,
scoring, tables and figures) derives its list, order and labels from here.

Controllers are also pluggable: a user's package registers one through the Python entry-point
group ``eha.controllers`` (see docs/architecture.md section 5, "Extending"); the entry point
loads a :class:`ControllerEntry` (or a dict of its fields).
"""

import functools
import importlib
from collections.abc import Mapping
from dataclasses import dataclass
from importlib.metadata import EntryPoints, entry_points
from typing import Any, cast

ENTRY_POINT_GROUP = 'eha.controllers'


def load(path: str) -> Any:
    """The object named by 'package.module:attribute'."""
    module, _, attr = path.partition(':')
    obj: Any = importlib.import_module(module)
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
    (docs/architecture.md section 4, "Core API"). ``uses_observers``: whether the laws receive the
    observers' estimates (False: they receive 0; the observers still run and are recorded).
    """

    name: str
    label: str
    outer: str
    inner: str
    uses_observers: bool = True
    description: str = ''
    #: the ControllerGains fields ``eha tune`` searches (a plug-in's; the built-ins':
    #: eha_bringup/commands/tune.py TUNABLE)
    tunable: tuple[str, ...] = ()

    def classes(self) -> tuple[Any, Any]:
        return load(self.outer), load(self.inner)


#: built-in controllers: the paper's Tables 2-3 order, then the practitioner's baselines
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
    # the practitioner's baselines (docs/paper-mapping.md section 11)
    ControllerEntry('pidff', 'PID-FF', 'eha_controller.pidff:PIDFFOuter',
                    'eha_controller.pidff:PIDFFInner', uses_observers=False,
                    description='PID position loop with velocity/acceleration feedforward + '
                                'PI force loop, anti-windup (Merritt; Jelali & Kroll)'),
    ControllerEntry('adrc', 'ADRC', 'eha_controller.adrc:ADRCOuter',
                    'eha_controller.pidff:PIDFFInner', uses_observers=False,
                    description='linear ADRC: third-order LESO + PD, bandwidth-parametrised '
                                '(Gao 2003) + PI force loop'),
)
DEFAULT_CONTROLLER = 'proposed'

_controllers: dict[str, ControllerEntry] | None = None


@functools.cache
def _installed() -> Any:
    """Every installed entry point (importlib.metadata.entry_points(): SelectableGroups on
    Python 3.11, EntryPoints from 3.12; both select() alike)."""
    return entry_points()


def installed_entry_points(**params: str) -> EntryPoints:
    """The installed entry points that match ``params`` (``group=...``, ``name=...``), from
    the process's one scan: a scan reads every distribution's metadata (200 of them in the
    venv: 0.01-0.03 s), and the controllers' plug-ins here and numba's extensions
    (eha_plant.jit) share it."""
    return cast(EntryPoints, _installed().select(**params))


def _entry_points() -> list[ControllerEntry]:
    out = []
    for ep in installed_entry_points(group=ENTRY_POINT_GROUP):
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


def controllers() -> dict[str, ControllerEntry]:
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


def controller_names() -> tuple[str, ...]:
    return tuple(controllers())


def controller(name: str) -> ControllerEntry:
    """The ControllerEntry of ``name``; ValueError naming the choices otherwise."""
    entries = controllers()
    if name not in entries:
        raise ValueError(f'unknown controller {name!r} (choose from {", ".join(entries)})')
    return entries[name]


def label(name: str) -> str:
    """Display label of a controller (the name itself for an unknown one)."""
    entry = controllers().get(name)
    return entry.label if entry is not None else str(name)


#: reference trajectories (eha_controller.trajectory), in report order: the paper's two
#: (Section 4.1), then the held-out ones
TRAJECTORIES = ('vfs', 'ramp', 'multisine', 'scurve')
TRAJECTORY_LABELS = {'vfs': 'variable-frequency sine', 'ramp': 'smoothed ramp',
                     'multisine': 'multi-sine 0.5-5 Hz (held out)',
                     'scurve': 'point-to-point S-curve moves (held out)'}
#: the trajectories tuning never sees (``eha tune`` trains on the others only; issue 19):
#: the evaluation on them is held out
HELD_OUT_TRAJECTORIES = ('multisine', 'scurve')
#: the paper's trajectories (Tables 2-3): the default of ``eha compare`` through the nodes
PAPER_TRAJECTORIES = tuple(t for t in TRAJECTORIES if t not in HELD_OUT_TRAJECTORIES)
DEFAULT_TRAJECTORY = 'vfs'


def held_out(trajectory: str) -> bool:
    """Whether ``trajectory`` is held out of tuning."""
    return trajectory in HELD_OUT_TRAJECTORIES


#: a parameter's (default, unit, min, max): a str default is a choice (min, max None)
Range = tuple[float | str, str, float | None, float | None]

#: the time profile every fault type shares (eha_plant.fault.FaultProfile): name ->
#: (default, unit, min, max). Level p(t) = 0 before t0, 1 - exp(-alpha (t - t0)) after
#: (eq. 6; alpha = 0: a step), 0 again from t_clear on (t_clear > t0; negative: never).
PROFILE_PARAMETERS: dict[str, Range] = {
    't0': (-1.0, 's', -1.0, 1e6),
    'alpha': (0.0, '1/s', 0.0, 1e6),
    't_clear': (-1.0, 's', -1.0, 1e6),
}


@dataclass(frozen=True)
class FaultType:
    """One fault type (docs/faults.md).

    ``parameters``: name -> (default, unit, min, max) (a str default: a choice among
    ``choices[name]``), declared on the plant as ``<prefix>.<name>``; ``stage``: 'flow'
    (inside the integrator), 'actuator' (u -> u) or 'sensor' ((z, v, F) -> measured);
    ``profile``: the class ('module:Class') of its plant stage or profile; ``service``: the
    std_srvs/SetBool service that starts (true) or clears (false) it while running;
    ``truth``: the fields it adds to /eha/plant/truth; ``code``: its bit in the
    ``fault_code`` of the truth and the ``alarm_code`` of the monitor."""

    name: str
    label: str
    acts_on: str
    profile: str
    parameters: dict[str, Range]
    service: str
    stage: str = 'flow'
    prefix: str = ''
    truth: tuple[str, ...] = ()
    code: int = 0
    choices: tuple[tuple[str, tuple[str, ...]], ...] = ()
    #: (parameter, neutral value) pairs scaled by a fault severity X (``--fault-severity``):
    #: value(X) = neutral + X (value - neutral); X = 0 is the fault-free twin (no fault)
    magnitude: tuple[tuple[str, float], ...] = ()

    @property
    def param_prefix(self) -> str:
        return self.prefix or f'faults.{self.name}'

    def param(self, name: str) -> str:
        return f'{self.param_prefix}.{name}'

    def choice(self, name: str) -> tuple[str, ...]:
        return dict(self.choices).get(name, ())


def _with_profile(params: Mapping[str, Range], alpha: float = 0.0) -> dict[str, Range]:
    return {**params, **PROFILE_PARAMETERS, 'alpha': (alpha, '1/s', 0.0, 1e6)}


FAULT_TYPES = {
    # unchanged from before the registry: rows fault.cf0, fault.alpha, fault.t0
    'leakage': FaultType(
        'leakage', 'internal leakage (eq. 5-6)', 'flow: Q_L += Cf(t) sqrt(|P_L|) sign(P_L)',
        'eha_plant.fault:LeakageFault',
        {'cf0': (3.5e-11, 'm^3/(s Pa^0.5)', 0.0, 1e-5), 'alpha': (10.0, '1/s', 1e-6, 1e6),
         't0': (-1.0, 's', -1.0, 1e6)},
        '/eha/plant/inject_fault', stage='flow', prefix='fault', truth=('cf',), code=1,
        magnitude=(('cf0', 0.0),)),
    'valve_loe': FaultType(
        'valve_loe', 'valve loss of effectiveness', 'actuator: u -> rho(t) u (ks -> rho ks, '
        'eq. 2 is linear in u)', 'eha_plant.faults:ValveLOE',
        _with_profile({'rho': (0.5, '1', 1e-6, 1.0)}),
        '/eha/plant/faults/valve_loe', stage='actuator', truth=('loe_rho',), code=2,
        magnitude=(('rho', 1.0),)),
    'valve_bias': FaultType(
        'valve_bias', 'valve bias', 'actuator: u -> u + b(t)', 'eha_plant.faults:ValveBias',
        _with_profile({'bias': (2e-3, 'V', -10.0, 10.0)}),
        '/eha/plant/faults/valve_bias', stage='actuator', truth=('valve_bias',), code=4,
        magnitude=(('bias', 0.0),)),
    'position_sensor': FaultType(
        'position_sensor', 'position sensor fault', 'sensor: z_meas = z + b(t) (bias), '
        'z + d (t - t0) (drift) or z(t0) (stuck)', 'eha_plant.faults:PositionSensorFault',
        _with_profile({'mode': ('bias', '', None, None), 'bias': (1e-3, 'm', -1.0, 1.0),
                       'drift': (1e-3, 'm/s', -1.0, 1.0)}),
        '/eha/plant/faults/position_sensor', stage='sensor', truth=('z_meas_err',), code=8,
        choices=(('mode', ('bias', 'drift', 'stuck')),),
        magnitude=(('bias', 0.0), ('drift', 0.0))),
    'pressure_sensor': FaultType(
        'pressure_sensor', 'load-pressure sensor fault', 'sensor: F_meas = A (g(t) P_L + '
        'b(t)) (bias b or gain g)', 'eha_plant.faults:PressureSensorFault',
        _with_profile({'mode': ('bias', '', None, None), 'bias': (1e5, 'Pa', -1e8, 1e8),
                       'gain': (0.8, '1', 0.0, 10.0)}),
        '/eha/plant/faults/pressure_sensor', stage='sensor', truth=('F_meas_err',), code=16,
        choices=(('mode', ('bias', 'gain')),),
        magnitude=(('bias', 0.0), ('gain', 1.0))),
}
FAULT_NAMES = tuple(FAULT_TYPES)


def fault_type(name: str) -> FaultType:
    """The FaultType of ``name``; ValueError naming the choices otherwise."""
    if name not in FAULT_TYPES:
        raise ValueError(f'unknown fault type {name!r} (choose from {", ".join(FAULT_TYPES)})')
    return FAULT_TYPES[name]


def staged_truth_fields() -> tuple[str, ...]:
    """The /eha/plant/truth fields of the staged fault types (after fault_code)."""
    return tuple(n for f in FAULT_TYPES.values() if f.stage != 'flow' for n in f.truth)


def fault_names(code: float) -> tuple[str, ...]:
    """The fault types whose bits are set in ``code`` (truth fault_code, monitor alarm_code)."""
    code = int(round(code))
    return tuple(f.name for f in FAULT_TYPES.values() if code & f.code)


@dataclass(frozen=True)
class Case:
    """A scenario case: the fault it schedules (type, onset [s], parameters) or none.

    ``fault_parameters``: (name, value) pairs of the fault type's parameters (the others keep
    their defaults), at severity 1; :func:`fault_rows` scales the magnitudes by a severity."""

    name: str
    label: str
    fault: str | None = None
    t0: float | None = None
    fault_parameters: tuple[tuple[str, Any], ...] = ()


CASES = {
    'case1': Case('case1', 'disturbances only'),
    # Cf0 = 6e-8: the smallest round value at which every paper controller's eRMS rises by
    # >= 15 % on vfs and ramp (tuned gains, ideal; docs/faults.md section 5): a leak flow at
    # the operating load pressure of 1.1x (vfs) and 3x (ramp) the flow the motion needs
    'case2': Case('case2', 'leakage fault at 10 s, Cf0 = 6e-8 (a leak that matters)',
                  'leakage', 10.0, (('alpha', 10.0), ('cf0', 6e-8))),
    'case2-mild': Case('case2-mild', 'leakage fault at 10 s, Cf0 = 3.5e-11 (the paper\'s '
                       '3.5e-8 with P_L in MPa)', 'leakage', 10.0,
                       (('alpha', 10.0), ('cf0', 3.5e-11))),
    'case2-severe': Case('case2-severe', 'leakage fault at 10 s, Cf0 read in SI', 'leakage',
                         10.0, (('alpha', 10.0), ('cf0', 3.5e-8))),
    # the magnitudes below: each raises every paper controller's post-fault eRMS by >= 1.19x
    # over its twin's on vfs and ramp, none loses tracking (tuned gains, ideal, 30 s runs:
    # docs/faults.md section 5)
    'valve_loe': Case('valve_loe', 'valve loss of effectiveness at 10 s (rho = 0.7)',
                      'valve_loe', 10.0, (('alpha', 10.0), ('rho', 0.7))),
    'valve_bias': Case('valve_bias', 'valve bias at 10 s (0.05 V, 0.5 % of u_max)',
                       'valve_bias', 10.0, (('alpha', 10.0), ('bias', 0.05))),
    'position_sensor': Case('position_sensor', 'position sensor bias at 10 s (20 um)',
                            'position_sensor', 10.0, (('mode', 'bias'), ('bias', 2e-5))),
    'pressure_sensor': Case('pressure_sensor', 'pressure sensor bias at 10 s (2 bar, '
                            '1.25 % of a 16 MPa full scale)', 'pressure_sensor', 10.0,
                            (('mode', 'bias'), ('bias', 2e5))),
}


def fault_rows(case: 'str | Case', severity: float = 1.0) -> dict[str, Any]:
    """{plant row: value} that schedule ``case``'s fault at ``severity`` (a factor on each
    magnitude of FaultType.magnitude, about its neutral value; 0: no fault at all, the
    fault-free twin). Empty for a case without a fault. ValueError for a bad severity."""
    c = CASES[case] if isinstance(case, str) else case
    severity = float(severity)
    if not severity >= 0.0 or severity == float('inf'):
        raise ValueError(f'fault severity must be finite and >= 0, got {severity!r}')
    if c.fault is None or severity == 0.0:
        return {}
    ftype = fault_type(c.fault)
    params: dict[str, Any] = dict(c.fault_parameters)
    for name, neutral in ftype.magnitude:
        if name in params:
            params[name] = neutral + severity * (params[name] - neutral)
    for name, value in params.items():
        default, _unit, lo, hi = ftype.parameters[name]
        if isinstance(default, str):
            continue
        if (lo is not None and value < lo) or (hi is not None and value > hi):
            raise ValueError(f'{c.name} at severity {severity:g}: {ftype.param(name)} = '
                             f'{value:g} is outside [{lo:g}, {hi:g}]')
    return {ftype.param('t0'): float(cast(float, c.t0)),
            **{ftype.param(n): v for n, v in params.items()}}


CASE_NAMES = tuple(CASES)
DEFAULT_CASE = 'case1'

MODES = ('lockstep', 'realtime')
LAYOUTS = ('composed', 'processes')
