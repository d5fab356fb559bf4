"""The plant block of the block table (eha_common.blocks): the simulated EHA as a core.

Built from the plant's parameter values (``plant.*``, ``disturbance.*``, ``fault.*``,
``initial.z``, ``rk4_substeps``, ``valve.u_max``, ``seed``): ``sample(k, t)`` gives its
outputs at t_k (the measured state y_k, through the sensor stages, and the scoring truth with
the true state), ``advance(u)`` integrates eq. (1)-(7) to t_k+1 with u held, clamped to the
valve's range +-``valve.u_max`` (a real servo valve saturates; clamps are counted) and passed
through the actuator stages (eha_plant.stages).
"""

import math

import numpy as np

from eha_common import topics as T
from eha_plant.disturbance import LumpedDisturbance
from eha_plant.fault import LeakageFault
from eha_plant.model_params import plant_parameters
from eha_plant.plant import EHAPlant
from eha_plant.stages import build as build_stages


def disturbance_from(values):
    return LumpedDisturbance(
        **{k.split('.', 1)[1]: v for k, v in values.items() if k.startswith('disturbance.')}
    ).validate()


def fault_from(values):
    t0 = values['fault.t0']
    return LeakageFault(values['fault.cf0'], values['fault.alpha'], t0 if t0 >= 0 else None)


def check(values):
    """Raise ValueError for an inconsistent set of plant values."""
    plant_parameters(values)
    disturbance_from(values)
    fault_from(values)


class PlantCore:
    def __init__(self, values, ts):
        self.ts = float(ts)
        self.fault = fault_from(values)
        self.u_max = values['valve.u_max']
        self.clamped = 0
        self.plant = EHAPlant(plant_parameters(values), disturbance_from(values), self.fault,
                              x0=(values['initial.z'], 0.0, 0.0),
                              substeps=values['rk4_substeps'])
        # the one generator of every random stage (seeded: the engine and the nodes agree)
        self.rng = np.random.default_rng(values['seed'])
        self.actuator, self.sensor = build_stages(values, self.ts, self.rng)

    def warm_up(self):
        """Compile / load the jitted RK4 kernel now, not in the first (timed) period."""
        EHAPlant(self.plant.params, self.plant.disturbance, None,
                 substeps=self.plant.substeps).step(0.0, self.ts)

    def apply(self, values):
        """An accepted live change: new physics, disturbance and fault settings from now on."""
        self.fault.cf0 = values['fault.cf0']
        self.fault.alpha = values['fault.alpha']
        if values['fault.t0'] >= 0:
            self.fault.start(values['fault.t0'])
        self.u_max = values['valve.u_max']
        self.plant = EHAPlant(plant_parameters(values), disturbance_from(values), self.fault,
                              x0=self.plant.state, t0=self.plant.t,
                              substeps=self.plant.substeps)

    def fault_active(self, t):
        return self.fault.active and t >= self.fault.t0

    def sample(self, k, t):
        """{topic: values} at t_k: /eha/state (z, v, F) and /eha/plant/truth."""
        tr = self.plant.truth()
        x = self.plant.state
        measured = self.sensor(t, x) if self.sensor else x
        return {T.STATE: measured,
                T.TRUTH: (tr.sigma1, tr.sigma2, tr.cf, tr.p_l,
                          1.0 if self.fault_active(t) else 0.0, *x)}

    def advance(self, u):
        """Integrate [t_k, t_k+1] with u held (clamped to +-u_max); returns the u applied.
        Raises ValueError / FloatingPointError if u is not finite or the state diverges."""
        u = float(u)
        if not math.isfinite(u):
            raise ValueError(f'valve command must be finite, got {u!r}')
        if abs(u) > self.u_max:
            self.clamped += 1
            u = math.copysign(self.u_max, u)
        if self.actuator:
            u = self.actuator(self.plant.t, u)
        self.plant.step(u, self.ts)
        return u
