"""Actuator and sensor faults as plant stages (eha_plant.stages), one class per entry of
``eha_common.registry.FAULT_TYPES`` (docs/faults.md). The internal-leakage fault (eq. 5-6)
acts inside the integrator (``eha_plant.fault.LeakageFault``) and has no stage.

Every stage is built from the plant's values (rows ``faults.<type>.<param>``, see
:func:`param_rows`), has the shared time profile (``eha_plant.fault.FaultProfile``), and
provides ``__call__(t, x)``, ``truth(t) -> values of its truth fields``, ``apply(values)`` (a
live parameter change) and ``profile`` (``start(t)``, ``clear()``, ``on(t)``). ``__call__``
runs a ``@jitable`` step of the profile's numbers (``FaultProfile.kernel_args``) that the
stage also declares to the jitted closed loop (``jit_step()``, an eha_plant.jit.JitStep over
the stage signals of eha_plant.stages; ``jit_off(ts)``: a stage that never acts).
"""

from collections.abc import Sequence
from typing import Any

import numpy as np
from eha_common.params import ParamSpec, Values
from eha_common.registry import FAULT_TYPES, FaultType, load

from eha_plant.fault import FaultProfile, profile_level, profile_on
from eha_plant.jit import JitStep, jitable

#: the jitted steps' mode codes of the sensor faults (the index of the mode)
POSITION_MODES = ('bias', 'drift', 'stuck')
PRESSURE_MODES = ('bias', 'gain')
#: the profile's numbers every fault step reads first (FaultProfile.kernel_args)
PROFILE = ('t0', 't_clear', 'alpha')


@jitable
def loe_rho(rho: float, level: float) -> float:
    """rho(t) = 1 - (1 - rho) p(t) of the valve loss of effectiveness."""
    return 1.0 - (1.0 - rho) * level


@jitable
def valve_loe(t: float, t0: float, t_clear: float, alpha: float, rho: float,
              u: float) -> float:
    """u -> rho(t) u of the valve loss of effectiveness at t."""
    return loe_rho(rho, profile_level(t, t0, t_clear, alpha)) * u


@jitable
def valve_bias(t: float, t0: float, t_clear: float, alpha: float, bias: float,
               u: float) -> float:
    """u -> u + b p(t) [V]."""
    return u + bias * profile_level(t, t0, t_clear, alpha)


@jitable
def position_fault(t: float, t0: float, t_clear: float, alpha: float, mode: int,
                   bias: float, drift: float, z: float, last: float, has_last: bool,
                   held: float, has_held: bool
                   ) -> tuple[float, float, bool, float, bool]:
    """(measured z, last, has_last, held, has_held): z + b p(t) (mode 0, bias), z + d (t - t0)
    (1, drift) or (2, stuck) the last measured value before the onset (``held``, taken
    once per onset), while the fault is on; ``last``: the previous measured value."""
    zm = z
    if profile_on(t, t0, t_clear):
        if mode == 0:
            zm = z + bias * profile_level(t, t0, t_clear, alpha)
        elif mode == 1:
            zm = z + drift * (t - t0)
        else:
            if not has_held:
                held = last if has_last else z
                has_held = True
            zm = held
    else:
        has_held = False
    return zm, zm, True, held, has_held


@jitable
def pressure_fault(t: float, t0: float, t_clear: float, alpha: float, gain_mode: bool,
                   A: float, bias: float, gain: float, f: float) -> float:
    """Measured F at t (:func:`pressure_reading` with the level p(t))."""
    return pressure_reading(f, gain_mode, A, bias, gain, profile_level(t, t0, t_clear, alpha))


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

    @classmethod
    def from_values(cls, values: Values, ts: float, rng: np.random.Generator | None) -> Any:
        """The stage (always built: a service may start the fault at any time)."""
        return cls(values, ts)

    @classmethod
    def jit_off(cls, ts: float) -> JitStep:
        """The declaration of a stage whose fault never acts (the rows' defaults)."""
        defaults = {r.name: r.default for r in param_rows()}
        defaults['plant.A'] = 1.0
        off: _Stage = cls(defaults, ts)
        off.profile.clear()
        return off.jit_step()

    def jit_step(self) -> JitStep:
        """The stage's step for the jitted closed loop (each fault type declares its own)."""
        raise NotImplementedError(type(self).__name__)

    def _jit(self, function: Any, args: tuple[str, ...], outputs: tuple[str, ...],
             **params: Any) -> JitStep:
        """The step of ``function(t, t0, t_clear, alpha, *args)`` (the profile's numbers
        now, ``params``: the fault's)."""
        profile = dict(zip(PROFILE, (float(x) for x in self.profile.kernel_args()), strict=True))
        return JitStep(function, ('t', *PROFILE, *args), outputs, params={**profile, **params})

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


class _ValveStage(_Stage):
    """An actuator fault of one magnitude ``PARAM``: u -> ``function(t, profile, value, u)``;
    truth reports ``now(t)``."""

    PARAM: str

    @staticmethod
    def function(*args: Any, **kwargs: Any) -> Any:
        raise NotImplementedError

    def now(self, t: float) -> float:
        raise NotImplementedError

    def __call__(self, t: float, u: float) -> float:
        out: float = self.function(t, *self.profile.kernel_args(), self.values[self.PARAM], u)
        return out

    def jit_step(self) -> JitStep:
        return self._jit(self.function, (self.PARAM, 'u'), ('u',),
                         **{self.PARAM: float(self.values[self.PARAM])})

    def truth(self, t: float) -> tuple[float, ...]:
        return (self.now(t),)


class ValveLOE(_ValveStage):
    """u -> rho(t) u, rho(t) = 1 - (1 - rho) p(t): ks -> rho ks (eq. 2 is linear in u)."""

    TYPE, PARAM = 'valve_loe', 'rho'
    function = staticmethod(valve_loe)

    def now(self, t: float) -> float:
        return loe_rho(self.values['rho'], self.profile.level(t))


class ValveBias(_ValveStage):
    """u -> u + b p(t) [V]."""

    TYPE, PARAM = 'valve_bias', 'bias'
    function = staticmethod(valve_bias)

    def now(self, t: float) -> float:
        b: float = self.values['bias']
        return b * self.profile.level(t)


class PositionSensorFault(_Stage):
    """Measured z: z + b p(t) (bias), z + d (t - t0) while on (drift), or the last
    measured value before the onset (stuck)."""

    TYPE = 'position_sensor'

    def __init__(self, values: Values, ts: float) -> None:
        self.last = 0.0              # last published measured position (if has_last)
        self.has_last = False
        self.held = 0.0              # stuck: the value held (if has_held)
        self.has_held = False
        self.err = 0.0
        super().__init__(values, ts)

    def __call__(self, t: float, x: Sequence[float]) -> tuple[float, float, float]:
        z, v, f = x
        zm, self.last, self.has_last, self.held, self.has_held = position_fault(
            t, *self.profile.kernel_args(), POSITION_MODES.index(self.values['mode']),
            self.values['bias'], self.values['drift'], z, self.last, self.has_last,
            self.held, self.has_held)
        self.err = zm - z
        return (zm, v, f)

    def jit_step(self) -> JitStep:
        step = self._jit(position_fault, ('mode', 'bias', 'drift', 'z', 'last', 'has_last',
                                          'held', 'has_held'),
                         ('z', 'last', 'has_last', 'held', 'has_held'),
                         mode=POSITION_MODES.index(self.values['mode']),
                         bias=float(self.values['bias']), drift=float(self.values['drift']))
        return JitStep(step.function, step.args, step.outputs, step.params,
                       state={'last': self.last, 'has_last': self.has_last,
                              'held': self.held, 'has_held': self.has_held})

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
        fm = pressure_fault(t, *self.profile.kernel_args(), self.values['mode'] == 'gain',
                            self.A, self.values['bias'], self.values['gain'], f)
        self.err = fm - f
        return (z, v, fm)

    def jit_step(self) -> JitStep:
        return self._jit(pressure_fault, ('gain_mode', 'A', 'bias', 'gain', 'F'), ('F',),
                         gain_mode=self.values['mode'] == 'gain', A=float(self.A),
                         bias=float(self.values['bias']), gain=float(self.values['gain']))

    def truth(self, t: float) -> tuple[float, ...]:
        return (self.err,)


def stage_types(stage: str) -> list[FaultType]:
    """The FaultTypes acting as ``stage`` ('actuator' or 'sensor'), in registry order."""
    return [f for f in FAULT_TYPES.values() if f.stage == stage]


def stage_classes(stage: str) -> tuple[Any, ...]:
    """The stage classes of the fault types acting as ``stage``, in registry order."""
    return tuple(load(f.profile) for f in stage_types(stage))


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
