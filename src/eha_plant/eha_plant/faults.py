"""Actuator and sensor faults as plant stages (eha_plant.stages), one class per entry of
``eha_common.registry.FAULT_TYPES`` (docs/faults.md). The internal-leakage fault (eq. 5-6)
acts inside the integrator (``eha_plant.fault.LeakageFault``) and has no stage.

Every stage is built from the plant's values (rows ``faults.<type>.<param>``, see
:func:`param_rows`), has the shared time profile (``eha_plant.fault.FaultProfile``), and
provides ``__call__(t, x)``, ``truth(t) -> values of its truth fields``, ``apply(values)`` (a
live parameter change) and ``profile`` (``start(t)``, ``clear()``, ``on(t)``).
"""

from collections.abc import Mapping, Sequence
from typing import Any, cast

import numpy as np
import numpy.typing as npt
from eha_common.params import ParamSpec, Values
from eha_common.registry import FAULT_TYPES, FaultType, load

from eha_plant.fault import FaultProfile
from eha_plant.jit import jitable

#: the kernel's mode codes of the sensor faults (``kernel_config``)
POSITION_MODES = ('bias', 'drift', 'stuck')
PRESSURE_MODES = ('bias', 'gain')
#: the staged fault types in the rows of ``kernel_config``
KERNEL_ORDER = ('valve_loe', 'valve_bias', 'position_sensor', 'pressure_sensor')


@jitable
def loe_rho(rho: float, level: float) -> float:
    """rho(t) = 1 - (1 - rho) p(t) of the valve loss of effectiveness."""
    return 1.0 - (1.0 - rho) * level


@jitable
def pressure_reading(f: float, gain_mode: bool, A: float, bias: float, gain: float,
                     level: float) -> float:
    """Measured F: F + A b p(t) (bias b [Pa]) or (1 + (g - 1) p(t)) F (gain g)."""
    if gain_mode:
        return (1.0 + (gain - 1.0) * level) * f
    return f + A * bias * level


class _Stage:
    TYPE = ''

    def __init__(self, values: Values, ts: float) -> None:
        self.ftype = FAULT_TYPES[self.TYPE]
        self.profile = FaultProfile.from_values(values, self.ftype.param_prefix)
        self.apply(values)

    def p(self, name: str, values: Values) -> Any:
        return values[self.ftype.param(name)]

    def apply(self, values: Values) -> None:
        """A live change of the magnitude, rate or clearing time (the onset is the
        service's or the scheduled t0's)."""
        self.values: dict[str, Any] = {n: self.p(n, values) for n in self.ftype.parameters}
        self.profile.set_alpha(self.values['alpha'])
        t0, tc = self.values['t0'], self.values['t_clear']
        if t0 >= 0 and self.profile.t0 != t0:
            self.profile.start(t0)
        self.profile.t_clear = tc if tc >= 0 and (self.profile.t0 is None
                                                  or tc > self.profile.t0) else None


class ValveLOE(_Stage):
    """u -> rho(t) u, rho(t) = 1 - (1 - rho) p(t): ks -> rho ks (eq. 2 is linear in u)."""

    TYPE = 'valve_loe'

    def rho(self, t: float) -> float:
        return loe_rho(self.values['rho'], self.profile.level(t))

    def __call__(self, t: float, u: float) -> float:
        return self.rho(t) * u

    def truth(self, t: float) -> tuple[float, ...]:
        return (self.rho(t),)


class ValveBias(_Stage):
    """u -> u + b p(t) [V]."""

    TYPE = 'valve_bias'

    def bias(self, t: float) -> float:
        b: float = self.values['bias']
        return b * self.profile.level(t)

    def __call__(self, t: float, u: float) -> float:
        return u + self.bias(t)

    def truth(self, t: float) -> tuple[float, ...]:
        return (self.bias(t),)


class PositionSensorFault(_Stage):
    """Measured z: z + b p(t) (bias), z + d (t - t0) while on (drift), or the last
    measured value before the onset (stuck)."""

    TYPE = 'position_sensor'

    def __init__(self, values: Values, ts: float) -> None:
        self.last: float | None = None  # last published measured position
        self.held: float | None = None  # stuck: the value held
        self.err = 0.0
        super().__init__(values, ts)

    def __call__(self, t: float, x: Sequence[float]) -> tuple[float, float, float]:
        z, v, f = x
        zm = z
        if self.profile.on(t):
            mode = self.values['mode']
            if mode == 'bias':
                zm = z + self.values['bias'] * self.profile.level(t)
            elif mode == 'drift':
                zm = z + self.values['drift'] * (t - cast(float, self.profile.t0))
            else:
                if self.held is None:
                    self.held = self.last if self.last is not None else z
                zm = self.held
        else:
            self.held = None
        self.last = zm
        self.err = zm - z
        return (zm, v, f)

    def truth(self, t: float) -> tuple[float, ...]:
        return (self.err,)


class PressureSensorFault(_Stage):
    """Measured F = A P_L: F + A b p(t) (bias b [Pa]) or (1 + (g - 1) p(t)) F (gain g)."""

    TYPE = 'pressure_sensor'

    def __init__(self, values: Values, ts: float) -> None:
        self.A = values['plant.A']
        self.err = 0.0
        super().__init__(values, ts)

    def apply(self, values: Values) -> None:
        super().apply(values)
        self.A = values['plant.A']

    def __call__(self, t: float, x: Sequence[float]) -> tuple[float, float, float]:
        z, v, f = x
        fm = pressure_reading(f, self.values['mode'] == 'gain', self.A, self.values['bias'],
                              self.values['gain'], self.profile.level(t))
        self.err = fm - f
        return (z, v, fm)

    def truth(self, t: float) -> tuple[float, ...]:
        return (self.err,)


def kernel_config(stages: Mapping[str, Any]) -> npt.NDArray[np.float64]:
    """The staged faults as one (4, 7) array for the jitted closed loop, rows in
    ``KERNEL_ORDER``: (t0, t_clear, alpha, mode, a, b, c), t0 / t_clear -1 when not set
    (a row with t0 < 0 never acts); valve_loe a = rho; valve_bias a = bias [V];
    position_sensor mode = POSITION_MODES index, a = bias [m], b = drift [m/s];
    pressure_sensor mode = PRESSURE_MODES index, a = bias [Pa], b = gain, c = A [m^2]."""
    out = np.full((len(KERNEL_ORDER), 7), 0.0)
    out[:, 0] = out[:, 1] = -1.0
    for i, name in enumerate(KERNEL_ORDER):
        st = stages.get(name)
        if st is None:
            continue
        out[i, :3] = st.profile.kernel_args()
        v = st.values
        if name == 'valve_loe':
            out[i, 4] = v['rho']
        elif name == 'valve_bias':
            out[i, 4] = v['bias']
        elif name == 'position_sensor':
            out[i, 3] = POSITION_MODES.index(v['mode'])
            out[i, 4], out[i, 5] = v['bias'], v['drift']
        else:
            out[i, 3] = PRESSURE_MODES.index(v['mode'])
            out[i, 4], out[i, 5], out[i, 6] = v['bias'], v['gain'], st.A
    return out


def stage_types(stage: str) -> list[FaultType]:
    """The FaultTypes acting as ``stage`` ('actuator' or 'sensor'), in registry order."""
    return [f for f in FAULT_TYPES.values() if f.stage == stage]


def _build(values: Values, ts: float, stage: str) -> list[Any]:
    return [load(f.profile)(values, ts) for f in stage_types(stage)]


def actuator_stages(values: Values, ts: float) -> list[Any]:
    return _build(values, ts, 'actuator')


def sensor_stages(values: Values, ts: float) -> list[Any]:
    return _build(values, ts, 'sensor')


def truth_fields() -> tuple[str, ...]:
    """The truth fields of every fault type (eha_common.topics.LAYOUTS[TRUTH])."""
    return tuple(name for f in FAULT_TYPES.values() for name in f.truth)


def param_rows() -> tuple[ParamSpec, ...]:
    """The plant's parameter rows of every staged fault type (``faults.<type>.<param>``;
    the leakage rows ``fault.*`` are in eha_plant.model_params)."""
    rows: list[ParamSpec] = []
    for f in FAULT_TYPES.values():
        if f.stage == 'flow':
            continue
        for name, (default, unit, lo, hi) in f.parameters.items():
            desc = f'{f.label}: {name}' + (f' [{unit}]' if unit else '')
            if name == 't0':
                desc += ('; scheduled onset of sim time, negative: none (or the service '
                         f'{f.service})')
            elif name == 'alpha':
                desc += '; evolution rate of eq. 6, 0: a step'
            elif name == 't_clear':
                desc += '; the fault clears at this sim time (> t0), negative: never'
            if isinstance(default, str):
                rows.append(ParamSpec(f.param(name), default, desc, choices=f.choice(name)))
            else:
                rows.append(ParamSpec(f.param(name), default, desc, min=lo, max=hi))
    return tuple(rows)
