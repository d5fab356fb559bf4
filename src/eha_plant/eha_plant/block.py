"""The plant block of the block table (eha_common.blocks): the simulated EHA as a core.

Built from the plant's parameter values (``plant.*``, ``disturbance.*``, ``fault.*``,
``initial.z``, ``rk4_substeps``, ``valve.u_max``, ``seed``, ``realism.*``): ``sample(k, t)``
gives its outputs at t_k (the measured state y_k, through the sensor stages, and the scoring
truth with the true state and the end-stop contact), ``advance(u)`` integrates eq. (1)-(7)
(with the bench's forces, eha_plant.plant.bench_force, when on) to t_k+1 with u held,
clamped to the valve's range +-``valve.u_max`` (a real servo valve saturates; clamps are
counted) and passed through the actuator stages (eha_plant.stages).
"""

import math
from collections.abc import Sequence
from typing import Any, cast

import numpy as np
from eha_common.params import Values
from eha_common.registry import FAULT_TYPES

from eha_common import topics as T
from eha_plant.disturbance import LumpedDisturbance
from eha_plant.fault import FaultProfile, LeakageFault
from eha_plant.jit import jitable
from eha_plant.model_params import plant_parameters
from eha_plant.plant import EHAPlant, end_stop_contact
from eha_plant.realism import mechanics_config
from eha_plant.stages import build as build_stages


def disturbance_from(values: Values) -> LumpedDisturbance:
    return LumpedDisturbance(
        **{k.split('.', 1)[1]: v for k, v in values.items() if k.startswith('disturbance.')}
    ).validate()


def fault_from(values: Values) -> LeakageFault:
    t0 = values['fault.t0']
    return LeakageFault(values['fault.cf0'], values['fault.alpha'], t0 if t0 >= 0 else None)


def check(values: Values) -> None:
    """Raise ValueError for an inconsistent set of plant values."""
    plant_parameters(values)
    disturbance_from(values)
    fault_from(values)


def initial_force(z0: float, mechanics: Sequence[float] | None) -> float:
    """F(0) [N]: 0, or with the bench's external load the force that holds it at z0 at rest
    (F0 + kl z0, eha_plant.plant.bench_force): a bench run starts from the piston held at
    z_d(0), as a real one starts with the loop closed, not from a falling load."""
    if mechanics is None:
        return 0.0
    return mechanics[5] + mechanics[6] * z0


@jitable
def valve_clamp(u: float, u_max: float) -> float:
    """u limited to the valve's range +-u_max [V] (a real servo valve saturates)."""
    return math.copysign(u_max, u) if abs(u) > u_max else u


class PlantCore:
    def __init__(self, values: Values, ts: float) -> None:
        self.ts = float(ts)
        self.fault = fault_from(values)
        self.u_max: float = values['valve.u_max']
        self.clamped = 0
        # the bench's forces inside the integrator (None: none, the unchanged kernel)
        self.mechanics = mechanics_config(values)
        z0 = values['initial.z']
        self.plant = EHAPlant(plant_parameters(values), disturbance_from(values), self.fault,
                              x0=(z0, 0.0, initial_force(z0, self.mechanics)),
                              substeps=values['rk4_substeps'], mechanics=self.mechanics)
        # the one generator of every random stage (seeded: the engine and the nodes agree)
        self.rng = np.random.default_rng(values['seed'])
        self.actuator, self.sensor = build_stages(values, self.ts, self.rng)
        # the staged fault types (eha_plant.faults), by name, in registry order
        staged = {s.TYPE: s for s in (*self.actuator.stages, *self.sensor.stages)
                  if getattr(s, 'TYPE', '')}
        self.fault_stages: dict[str, Any] = {n: staged[n] for n in FAULT_TYPES if n in staged}

    def fault_profile(self, name: str) -> LeakageFault | FaultProfile:
        """The object with start(t) / clear() / active / t0 of fault type ``name``."""
        if name == 'leakage':
            return self.fault
        profile: FaultProfile = self.fault_stages[name].profile
        return profile

    def warm_up(self) -> None:
        """Compile / load the jitted RK4 kernel now, not in the first (timed) period."""
        EHAPlant(self.plant.params, self.plant.disturbance, None,
                 substeps=self.plant.substeps, mechanics=self.mechanics).step(0.0, self.ts)

    def apply(self, values: Values) -> None:
        """An accepted live change: new physics, disturbance and fault settings from now on."""
        self.fault.cf0 = values['fault.cf0']
        self.fault.alpha = values['fault.alpha']
        if values['fault.t0'] >= 0:
            self.fault.start(values['fault.t0'])
        for stage in self.fault_stages.values():
            stage.apply(values)
        self.u_max = values['valve.u_max']
        self.plant = EHAPlant(plant_parameters(values), disturbance_from(values), self.fault,
                              x0=self.plant.state, t0=self.plant.t,
                              substeps=self.plant.substeps, mechanics=self.mechanics)

    def fault_active(self, t: float, name: str | None = None) -> bool:
        """Whether fault ``name`` (None: any) acts at t."""
        if name is None:
            return self.fault_code(t) != 0
        if name == 'leakage':
            return self.fault.active and t >= cast(float, self.fault.t0)
        on: bool = self.fault_stages[name].profile.on(t)
        return on

    def fault_code(self, t: float) -> int:
        """The bits (FaultType.code) of the fault types acting at t."""
        code = FAULT_TYPES['leakage'].code if self.fault_active(t, 'leakage') else 0
        for name, stage in self.fault_stages.items():
            if stage.profile.on(t):
                code |= FAULT_TYPES[name].code
        return code

    def sample(self, k: int, t: float) -> dict[str, tuple[float, ...]]:
        """{topic: values} at t_k: /eha/state (z, v, F) and /eha/plant/truth."""
        tr = self.plant.truth()
        x = self.plant.state
        measured = self.sensor(t, x) if self.sensor else x
        code = self.fault_code(t)
        staged = [v for s in self.fault_stages.values() for v in s.truth(t)]
        contact = end_stop_contact(x[0], self.mechanics) if self.mechanics else 0.0
        return {T.STATE: measured,
                T.TRUTH: (tr.sigma1, tr.sigma2, tr.cf, tr.p_l,
                          1.0 if code else 0.0, *x, float(code), *staged, contact)}

    def advance(self, u: float) -> float:
        """Integrate [t_k, t_k+1] with u held (clamped to +-u_max); returns the u applied.
        Raises ValueError / FloatingPointError if u is not finite or the state diverges."""
        u = float(u)
        if not math.isfinite(u):
            raise ValueError(f'valve command must be finite, got {u!r}')
        clamped = valve_clamp(u, self.u_max)
        if clamped != u:
            self.clamped += 1
            u = clamped
        if self.actuator:
            u = self.actuator(self.plant.t, u)
        self.plant.step(u, self.ts)
        return u
