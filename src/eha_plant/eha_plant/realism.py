"""Realistic sensing and actuation as plant stages (eha_plant.stages), from the plant's
``realism.*`` rows (eha_plant.model_params). Every row's default is "off", so the canonical
``ideal`` profile builds no stage and draws nothing. The ``realistic`` profile's values and
their sources are in eha_bringup.system (``REALISTIC``) and docs/paper-mapping.md section 7.

Actuator (u [V] -> u applied over the step, after the +-u_max clamp; eha_plant.actuation),
in this order:
- computation delay (``realism.compute_delay``): the command computed from the sample of
  step k is applied over step k+1 (over step 0: 0 V);
- DAC quantisation: u rounded to ``realism.dac_quantum`` [V];
- servo-valve input nonlinearity (``realism.valve_null_bias``, ``realism.valve_hysteresis``,
  ``realism.valve_deadband``, [V] of input): hysteresis as a play (backlash) operator of
  width h, y = min(max(y_prev, u - h/2), u + h/2), then the null bias b and the overlap as a
  dead zone of half-width d: x = y + b, u_out = x - d sign(x) for |x| > d, else 0;
- valve gain tolerance: ``u * realism.valve_gain`` (the real flow gain differs from ks);
- servo-valve spool dynamics, first or second order (``realism.valve_order``), bandwidth
  ``realism.valve_bandwidth`` [Hz], damping ``realism.valve_damping``. Discretised exactly
  over the control period (matrix exponential, command held): the stage returns the exact
  mean of the spool position over [t_k, t_k+1] (the plant holds one u per step) and carries
  the spool state exactly to t_k+1.

Sensor ((z, v, F) true -> measured):
- position encoder: Gaussian noise ``realism.z_noise`` then quantisation to
  ``realism.z_quantum`` (round to nearest);
- velocity: with ``realism.v_from_z`` the backward difference of the measured position,
  low-passed by an exact first-order filter at ``realism.v_cutoff`` Hz (0: none); otherwise
  the true v;
- force F = A P_L from pressure sensors (``realism.p_sensors``): 2 = two chamber sensors
  P1 = (Ps + P_L)/2, P2 = (Ps - P_L)/2 (symmetric critically-centred valve), each with noise
  ``realism.p_noise`` and quantisation ``realism.p_quantum``, P_L = P1 - P2; 1 = one
  differential P_L sensor with that noise and quantisation; 0 = the true F. Each reading is
  g p + o + noise before quantisation, with the gain error and offset of its sensor
  (``realism.p1_gain``, ``realism.p1_offset``; P2: ``realism.p2_*``; the P_L sensor: p1).

Inside the integrator (``mechanics_config``, eha_plant.plant.bench_force): seal friction
(Coulomb + Stribeck + viscous), the external load (preloaded spring) and the end stops.

Draw order per sample (one generator): z noise, then the pressure noises (P1, P2 or P_L).

Each stage class builds itself from the values (``from_values``: None when off;
``actuation.ACTUATOR`` and ``SENSOR`` hold them in the order above) and declares its step
for the jitted closed loop (``jit_step()``, an eha_plant.jit.JitStep over the stage signals
of eha_plant.stages: the same ``@jitable`` function its ``__call__`` runs), and
``jit_off(ts)``, the declaration of an absent stage (the same names and types).
"""

import math
from collections.abc import Sequence
from typing import Any, cast

import numpy as np
import numpy.typing as npt
from eha_common.params import Values

from eha_plant.actuation import ACTUATOR, quantise
from eha_plant.actuation import valve_matrices as valve_matrices  # re-exported
from eha_plant.jit import JitStep, jitable

Array = npt.NDArray[np.float64]
#: the fixed arguments of :func:`sense` (:meth:`Sensors.config`)
SenseConfig = tuple[float, float, bool, float, int, float, float, float, float, float,
                    float, float, float, float]


@jitable
def measured_force(f: float, A: float, Ps: float, p_sensors: int, pn: float, pq: float,
                   n1: float, n2: float, g1: float = 1.0, o1: float = 0.0, g2: float = 1.0,
                   o2: float = 0.0) -> float:
    """F = A P_L from the pressure sensors (``p_sensors`` 2: chambers P1 = (Ps + P_L)/2 with
    noise n1, gain g1, offset o1 and P2 = (Ps - P_L)/2 with n2, g2, o2; 1: one P_L sensor
    with n1, g1, o1; 0: the true F)."""
    if p_sensors == 2:
        p_l = f / A
        p1 = pressure_sample(0.5 * (Ps + p_l), pn, n1, pq, g1, o1)
        p2 = pressure_sample(0.5 * (Ps - p_l), pn, n2, pq, g2, o2)
        return A * (p1 - p2)
    if p_sensors == 1:
        return A * pressure_sample(f / A, pn, n1, pq, g1, o1)
    return f


@jitable
def encoder(z: float, zn: float, noise: float, zq: float) -> float:
    """Measured position: z plus zn * noise (a standard normal drawn only when zn > 0),
    quantised to zq."""
    return quantise(z + zn * noise if zn > 0.0 else z, zq)


@jitable
def velocity_from_position(zm: float, z_prev: float, has_prev: bool, v_f: float, va: float,
                           ts: float) -> float:
    """Low-passed (pole va) backward difference of the measured position: the new v_f."""
    raw = (zm - z_prev) / ts if has_prev else 0.0
    return va * v_f + (1.0 - va) * raw


@jitable
def pressure_sample(p: float, pn: float, noise: float, pq: float, gain: float = 1.0,
                    offset: float = 0.0) -> float:
    """One pressure reading: gain * p + offset (each only when not 1 / 0) plus pn * noise
    (drawn only when pn > 0), quantised to pq."""
    if gain != 1.0:
        p = gain * p
    if offset != 0.0:
        p = p + offset
    if pn > 0.0:
        p = p + pn * noise
    return quantise(p, pq)


class Sensors:
    """Encoder, velocity from it and pressure sensors (see the module docstring)."""

    def __init__(self, values: Values, ts: float, rng: np.random.Generator) -> None:
        self.rng = rng
        self.ts = float(ts)
        self.zq = values['realism.z_quantum']
        self.zn = values['realism.z_noise']
        self.v_from_z = values['realism.v_from_z']
        fc = values['realism.v_cutoff']
        self.va = math.exp(-2.0 * math.pi * fc * self.ts) if fc > 0.0 else 0.0
        self.p_sensors = values['realism.p_sensors']
        self.pn = values['realism.p_noise']
        self.pq = values['realism.p_quantum']
        self.A = values['plant.A']
        self.Ps = values['plant.Ps']
        self.p_err = cast(tuple[float, float, float, float], tuple(
            float(values.get(f'realism.{n}', d)) for n, d in (
                ('p1_gain', 1.0), ('p1_offset', 0.0), ('p2_gain', 1.0), ('p2_offset', 0.0))))
        self.z_prev = 0.0              # the previous measured position (if has_prev)
        self.has_prev = False
        self.v_f = 0.0
        self._config = self.config()

    @classmethod
    def from_values(cls, values: Values, ts: float,
                    rng: np.random.Generator | None) -> 'Sensors | None':
        if 'realism.z_quantum' not in values or not sensing_active(values):
            return None
        assert rng is not None, 'the sensors draw from the plant\'s generator'
        return cls(values, ts, rng)

    def draws(self) -> int:
        """Standard normals drawn per sample, in order (z noise, then the pressures)."""
        return int(self.zn > 0.0) + (self.p_sensors if self.pn > 0.0 else 0)

    def config(self) -> SenseConfig:
        """The fixed arguments of :func:`sense` (one tuple: the jitted loop passes it too)."""
        return (float(self.zq), float(self.zn), bool(self.v_from_z), float(self.va),
                int(self.p_sensors), float(self.pn), float(self.pq), float(self.A),
                float(self.Ps), self.ts, *self.p_err)

    def __call__(self, t: float, x: Sequence[float]) -> tuple[float, float, float]:
        z, v, f = x
        zm, v, f, self.z_prev, self.has_prev, self.v_f = sensors_step(
            z, v, f, self.rng.standard_normal(self.draws()), self._config, self.z_prev,
            self.has_prev, self.v_f)
        return (zm, v, f)

    def jit_step(self) -> JitStep:
        """The step with this sample's noise from a table drawn up front from the plant's
        generator (row k: the draws of sample k, in the order of :meth:`__call__`)."""
        draws = self.draws()
        return JitStep(sensors_step, ('z', 'v', 'F', 'noise', 'config', 'z_prev', 'has_prev',
                                      'v_f'),
                       ('z', 'v', 'F', 'z_prev', 'has_prev', 'v_f'),
                       params={'config': self._config},
                       state={'z_prev': self.z_prev, 'has_prev': self.has_prev,
                              'v_f': self.v_f},
                       tables={'noise': lambda n: self.rng.standard_normal((n, draws))})

    @classmethod
    def jit_off(cls, ts: float) -> JitStep:
        """The declaration of no sensor stage: the config of sensors that are all off."""
        off = {'realism.z_quantum': 0.0, 'realism.z_noise': 0.0, 'realism.v_from_z': False,
               'realism.v_cutoff': 0.0, 'realism.p_sensors': 0, 'realism.p_noise': 0.0,
               'realism.p_quantum': 0.0, 'plant.A': 1.0, 'plant.Ps': 0.0}
        step = cls(off, ts, np.random.default_rng(0)).jit_step()
        return JitStep(step.function, step.args, step.outputs, step.params, step.state,
                       {'noise': lambda n: np.zeros((n, 0))})


@jitable
def sensors_step(z: float, v: float, f: float, noise: Array, config: SenseConfig,
                 z_prev: float, has_prev: bool, v_f: float
                 ) -> tuple[float, float, float, float, bool, float]:
    """(z_m, v_m, F_m, z_prev, has_prev, v_f) of one sample (:func:`sense`), the measured
    position kept as the next sample's previous one."""
    zm, v, f, v_f = sense(z, v, f, noise, config, z_prev, has_prev, v_f)
    return zm, v, f, zm, True, v_f


@jitable
def sense(z: float, v: float, f: float, noise: Array, config: SenseConfig, z_prev: float,
          has_prev: bool, v_f: float) -> tuple[float, float, float, float]:
    """(z_m, v_m, F_m, v_f) of one sample: encoder, velocity from it (filter state v_f, the
    previous measured position z_prev if has_prev), pressure sensors; ``noise``: this
    sample's standard normals in draw order (z noise if zn > 0, then P1 or P_L, then P2 if
    pn > 0); ``config``: :meth:`Sensors.config`."""
    zq, zn, v_from_z, va, p_sensors, pn, pq, A, Ps, ts, g1, o1, g2, o2 = config
    j = 0
    nz = 0.0
    if zn > 0.0:
        nz = noise[0]
        j = 1
    zm = encoder(z, zn, nz, zq)
    if v_from_z:
        v_f = velocity_from_position(zm, z_prev, has_prev, v_f, va, ts)
        v = v_f
    n1 = n2 = 0.0
    if pn > 0.0 and p_sensors >= 1:
        n1 = noise[j]
        if p_sensors == 2:
            n2 = noise[j + 1]
    return zm, v, measured_force(f, A, Ps, p_sensors, pn, pq, n1, n2, g1, o1, g2, o2), v_f


def mechanics_config(values: Values) -> tuple[float, ...] | None:
    """The bench forces' tuple for eha_plant.plant.bench_force, or None when every one is
    off (the plant then integrates with the unchanged kernel)."""
    g = values.get
    cfg = (g('realism.friction_coulomb', 0.0), g('realism.friction_stribeck', 0.0),
           g('realism.stribeck_velocity', 0.01), g('realism.friction_viscous', 0.0),
           g('realism.friction_velocity', 1e-3), g('realism.load_force', 0.0),
           g('realism.load_stiffness', 0.0), g('realism.stroke_min', 0.0),
           g('realism.stroke_max', 0.0), g('realism.stop_stiffness', 1e8),
           g('realism.stop_damping', 2e4))
    on = (cfg[0] != 0.0 or cfg[1] != 0.0 or cfg[3] != 0.0 or cfg[5] != 0.0 or cfg[6] != 0.0
          or cfg[8] > cfg[7])
    return tuple(float(x) for x in cfg) if on else None


def sensing_active(values: Values) -> bool:
    return bool(values['realism.z_quantum'] > 0.0 or values['realism.z_noise'] > 0.0
                or values['realism.v_from_z'] or values['realism.p_sensors'] != 0)


#: the realism sensor stages in the order they apply (the module docstring)
SENSOR: tuple[Any, ...] = (Sensors,)


def _built(classes: Sequence[Any], values: Values, ts: float,
           rng: np.random.Generator | None) -> list[Any]:
    return [s for s in (c.from_values(values, ts, rng) for c in classes) if s is not None]


def actuator_stages(values: Values, ts: float, rng: np.random.Generator | None) -> list[Any]:
    return _built(ACTUATOR, values, ts, rng)


def sensor_stages(values: Values, ts: float, rng: np.random.Generator | None) -> list[Any]:
    return _built(SENSOR, values, ts, rng)
