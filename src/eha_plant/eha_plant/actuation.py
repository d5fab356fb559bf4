"""The servo valve's side of the realistic plant (eha_plant.realism describes every row):
the actuator stages (eha_plant.stages), u [V] -> u applied over the step, after the +-u_max
clamp, in the order of ``ACTUATOR``: computation delay, DAC quantisation, the valve's input
nonlinearity (hysteresis, null bias, overlap), its gain tolerance and the spool dynamics
(exact over the control period).

Each stage class builds itself from the plant's values (``from_values``: None when off),
runs a ``@jitable`` function in ``__call__`` and declares the same function for the jitted
closed loop (``jit_step()``, an eha_plant.jit.JitStep over the actuator signals ``t``, ``u``
of eha_plant.stages; ``jit_off(ts)``: an absent stage's declaration, the same names and
types).
"""

import math
from typing import Any, Self

import numpy as np
import numpy.typing as npt
from eha_common.params import Values

from eha_plant.jit import JitStep, jitable

Array = npt.NDArray[np.float64]


def expm(a: npt.ArrayLike) -> Array:
    """Matrix exponential (scaling and squaring of a Taylor series: small matrices only)."""
    a = np.asarray(a, dtype=float)
    norm = np.abs(a).sum(axis=1).max()
    s = max(0, int(math.ceil(math.log2(norm))) + 1) if norm > 0 else 0
    b = a / 2.0 ** s
    out: Array = np.eye(len(a))
    term = np.eye(len(a))
    for i in range(1, 20):
        term = term @ b / i
        out = out + term
    for _ in range(s):
        out = out @ out
    return out


def valve_matrices(order: int, bandwidth: float, damping: float,
                   ts: float) -> tuple[Array, Array, Array, float]:
    """(Ad, Bd, Cm, Dm) of the spool model x' = A x + B u, y = C x, exactly discretised with
    u held over ts: x_k+1 = Ad x_k + Bd u_k, mean of y over the step = Cm x_k + Dm u_k."""
    w = 2.0 * math.pi * bandwidth
    if order == 1:
        a = np.array([[-w]])
        b = np.array([[w]])
        c = np.array([[1.0]])
    elif order == 2:
        a = np.array([[0.0, 1.0], [-w * w, -2.0 * damping * w]])
        b = np.array([[0.0], [w * w]])
        c = np.array([[1.0, 0.0]])
    else:
        raise ValueError(f'realism.valve_order must be 0, 1 or 2, got {order!r}')
    n = len(a)
    # augmented exponential: [[A, B, 0], [0, 0, 0], ...] gives the state; integrating the
    # state over the step gives the mean: d/dt [x; u; I] = [[A, B, 0]; [0, 0, 0]; [C, 0, 0]]
    big = np.zeros((n + 2, n + 2))
    big[:n, :n] = a
    big[:n, n:n + 1] = b
    big[n + 1:, :n] = c
    e = expm(big * ts)
    ad, bd = e[:n, :n], e[:n, n]
    cm, dm = e[n + 1, :n] / ts, e[n + 1, n] / ts
    return ad, bd, cm, dm


@jitable
def valve_gain(u: float, gain: float) -> float:
    """u times the valve's real flow gain ratio [1]."""
    return u * gain


class _OneValueStage:
    """An actuator stage u -> ``function(u, value)`` of one value, the plant row ``ROW``,
    named ``PARAM`` in its jitted step; ``OFF``: the value of a stage that is absent (a
    no-op); built only where ``acts(value)``."""

    ROW: str
    PARAM: str
    OFF: float

    def __init__(self, value: float) -> None:
        self.value = float(value)

    @staticmethod
    def acts(value: float) -> bool:
        raise NotImplementedError

    @classmethod
    def from_values(cls, values: Values, ts: float,
                    rng: np.random.Generator | None) -> 'Self | None':
        value = values.get(cls.ROW, cls.OFF)
        return cls(value) if cls.acts(value) else None

    @staticmethod
    def function(*args: Any, **kwargs: Any) -> Any:
        raise NotImplementedError

    def __call__(self, t: float, u: float) -> float:
        out: float = self.function(u, self.value)
        return out

    def jit_step(self) -> JitStep:
        return JitStep(self.function, ('u', self.PARAM), ('u',), params={self.PARAM: self.value})

    @classmethod
    def jit_off(cls, ts: float) -> JitStep:
        return cls(cls.OFF).jit_step()


class ValveGain(_OneValueStage):
    """The valve's real flow gain over the nominal one [1]."""

    ROW, PARAM, OFF = 'realism.valve_gain', 'gain', 1.0
    function = staticmethod(valve_gain)

    @staticmethod
    def acts(value: float) -> bool:
        return value != 1.0


class ServoValve:
    """Spool dynamics, exact over the step; the spool starts at rest at 0."""

    def __init__(self, order: int, bandwidth: float, damping: float, ts: float) -> None:
        self.ad, self.bd, self.cm, self.dm = valve_matrices(order, bandwidth, damping, ts)
        self.x = np.zeros(len(self.ad))

    @classmethod
    def from_values(cls, values: Values, ts: float,
                    rng: np.random.Generator | None) -> 'ServoValve | None':
        order = values.get('realism.valve_order', 0)
        return cls(order, values['realism.valve_bandwidth'], values['realism.valve_damping'],
                   ts) if order else None

    def __call__(self, t: float, u: float) -> float:
        mean, self.x = valve_step(self.ad, self.bd, self.cm, self.dm, self.x, u)
        return mean

    def state(self) -> float:
        return float(self.x[0])

    def jit_step(self) -> JitStep:
        return _valve_jit_step(self.ad, self.bd, self.cm, float(self.dm), self.x)

    @classmethod
    def jit_off(cls, ts: float) -> JitStep:
        return _valve_jit_step(np.zeros((0, 0)), np.zeros(0), np.zeros(0), 0.0, np.zeros(0))


def _valve_jit_step(ad: Array, bd: Array, cm: Array, dm: float, x: Array) -> JitStep:
    return JitStep(valve_step, ('ad', 'bd', 'cm', 'dm', 'x', 'u'), ('u', 'x'),
                   params={'ad': ad, 'bd': bd, 'cm': cm, 'dm': dm}, state={'x': x})


@jitable
def valve_step(ad: Array, bd: Array, cm: Array, dm: float, x: Array,
               u: float) -> tuple[float, Array]:
    """(mean spool position over the step, spool state at t_k+1) with u held:
    mean = Cm x + Dm u, x_k+1 = Ad x + Bd u, the products summed in index order (the Python
    stage and the jitted loop agree bit for bit)."""
    n = x.shape[0]
    acc = 0.0
    for i in range(n):
        acc += cm[i] * x[i]
    mean = acc + dm * u
    x_next = np.empty(n)
    for i in range(n):
        acc = 0.0
        for j in range(n):
            acc += ad[i, j] * x[j]
        x_next[i] = acc + bd[i] * u
    return mean, x_next


@jitable
def quantise(x: float, q: float) -> float:
    """x rounded to the nearest multiple of q (q = 0: unchanged)."""
    return q * math.floor(x / q + 0.5) if q > 0.0 else x


class ComputeDelay:
    """One control period of computation delay: returns the command of the previous call
    (0 V at the first)."""

    def __init__(self) -> None:
        self.held = 0.0

    @classmethod
    def from_values(cls, values: Values, ts: float,
                    rng: np.random.Generator | None) -> 'ComputeDelay | None':
        return cls() if values.get('realism.compute_delay', False) else None

    def __call__(self, t: float, u: float) -> float:
        out, self.held = compute_delay(u, self.held)
        return out

    def jit_step(self) -> JitStep:
        return JitStep(compute_delay, ('u', 'held'), ('u', 'held'),
                       state={'held': self.held})

    @classmethod
    def jit_off(cls, ts: float) -> JitStep:
        return cls().jit_step()


@jitable
def compute_delay(u: float, held: float) -> tuple[float, float]:
    """(the command held from the previous period, the new one to hold)."""
    return held, u


class DAC(_OneValueStage):
    """The analog output's quantisation: u rounded to the nearest multiple of the quantum [V]."""

    ROW, PARAM, OFF = 'realism.dac_quantum', 'quantum', 0.0
    function = staticmethod(quantise)

    @staticmethod
    def acts(value: float) -> bool:
        return value > 0.0


class ValveInput:
    """Servo-valve null bias, hysteresis and overlap (dead zone) on the input [V]
    (:func:`valve_input`); the play starts at 0."""

    def __init__(self, null_bias: float, hysteresis: float, deadband: float) -> None:
        self.config = (float(null_bias), float(hysteresis), float(deadband))
        self.y = 0.0

    @classmethod
    def from_values(cls, values: Values, ts: float,
                    rng: np.random.Generator | None) -> 'ValveInput | None':
        if not valve_input_active(values):
            return None
        return cls(values['realism.valve_null_bias'], values['realism.valve_hysteresis'],
                   values['realism.valve_deadband'])

    def __call__(self, t: float, u: float) -> float:
        out, self.y = valve_input(u, self.config, self.y)
        return out

    def jit_step(self) -> JitStep:
        return JitStep(valve_input, ('u', 'config', 'y'), ('u', 'y'),
                       params={'config': self.config}, state={'y': self.y})

    @classmethod
    def jit_off(cls, ts: float) -> JitStep:
        return cls(0.0, 0.0, 0.0).jit_step()


@jitable
def dead_zone(x: float, d: float) -> float:
    """x - d sign(x) for |x| > d, else 0 (an overlapped spool's flow, d >= 0)."""
    if x > d:
        return x - d
    if x < -d:
        return x + d
    return 0.0


@jitable
def valve_input(u: float, config: tuple[float, float, float], y: float) -> tuple[float, float]:
    """(valve input after hysteresis, null bias and overlap, the play's new output y):
    ``config`` = (null bias b, hysteresis width h, dead-zone half-width d) [V];
    y' = min(max(y, u - h/2), u + h/2), out = dead_zone(y' + b, d)."""
    b, h, d = config
    y = min(max(y, u - 0.5 * h), u + 0.5 * h)
    return dead_zone(y + b, d), y


def valve_input_active(values: Values) -> bool:
    return any(values.get(f'realism.{n}', 0.0) != 0.0
               for n in ('valve_null_bias', 'valve_hysteresis', 'valve_deadband'))


#: the actuator stages in the order they apply
ACTUATOR: tuple[Any, ...] = (ComputeDelay, DAC, ValveInput, ValveGain, ServoValve)
