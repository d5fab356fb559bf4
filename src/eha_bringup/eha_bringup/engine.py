"""In-process closed loop: exactly the sampled data flow of architecture.md section 2.

At sample k (t_k = k Ts, k = 0 .. N-1, N = round(duration / Ts)):
    y_k, truth_k   = plant state and truth at t_k
    r_k            = trajectory(t_k)
    outer_k        = outer.step(t_k, y_k, r_k, sigma1_hat_{k-1})
    sigma1_hat_k   = mismatched.update(v_k, F_k, s_{k-1})
    sigma2_hat_k   = matched.update(v_k, F_k, u_{k-1})
    inner_k        = inner.step(t_k, y_k, outer_{k-1}, sigma2_hat_{k-1})
    plant.step(u_k, Ts)
Values of step -1 are zeros. The DBC receives 0 estimates (the observers still run and are
recorded).
"""

import math
from dataclasses import dataclass, field

import numpy as np
from eha_analysis.metrics import tracking_metrics
from eha_controller.gains import ControllerGains
from eha_controller.ntsmc import ZERO_OUTER
from eha_controller.registry import USES_OBSERVERS, make_controller
from eha_controller.trajectory import make_trajectory
from eha_observers.matched import MatchedObserver
from eha_observers.mismatched import MismatchedObserver
from eha_plant.fault import LeakageFault
from eha_plant.parameters import PlantParameters
from eha_plant.plant import EHAPlant

FIELDS = ('t', 'z', 'v', 'F', 'z_d', 'u', 'alpha2', 'alpha2_dot', 's', 'e1', 'e3',
          'sigma1_hat', 'sigma2_hat', 'sigma1', 'sigma2', 'cf', 'p_l', 'wa_norm', 'wc_norm')


@dataclass
class SimResult:
    controller: str
    scenario: object
    data: dict = field(default_factory=dict)

    def __getattr__(self, name):
        data = self.__dict__.get('data', {})
        if name in data:
            return data[name]
        raise AttributeError(name)

    @property
    def e(self):
        return self.data['z'] - self.data['z_d']

    def metrics(self):
        return tracking_metrics(self.data['t'], self.e, self.scenario.t_fault)


def run_in_process(controller, scenario, gains=None, duration=None, params=None):
    scenario.validate()
    gains = (gains or ControllerGains()).validate()
    params = (params or PlantParameters()).validate()
    if duration is not None:
        duration = float(duration)
        if not math.isfinite(duration) or duration <= 0.0:
            raise ValueError(f'duration must be finite and > 0, got {duration!r}')
    else:
        duration = scenario.duration
    Ts = scenario.Ts
    n = int(round(duration / Ts))
    traj = make_trajectory(scenario.trajectory)
    outer, inner = make_controller(controller, gains, params, Ts)
    use_do = USES_OBSERVERS[controller]
    fault = None
    if scenario.fault is not None:
        fault = LeakageFault(scenario.fault.cf0, scenario.fault.alpha, scenario.fault.t0)
    r0 = traj(0.0)
    plant = EHAPlant(params, scenario.disturbance, fault, x0=(r0.z_d, 0.0, 0.0),
                     substeps=scenario.substeps)
    do1 = MismatchedObserver(gains.kappa1, params, Ts)
    do2 = MatchedObserver(gains.kappa2, params, Ts)
    rec = {name: np.empty(n) for name in FIELDS}
    outer_prev = ZERO_OUTER
    s1_prev = s2_prev = 0.0
    u_prev = 0.0
    for k in range(n):
        t = k * Ts
        z, v, F = plant.state
        tr = plant.truth()
        ref = traj(t)
        outer_k = outer.step(t, z, v, F, ref, s1_prev if use_do else 0.0)
        s1 = do1.update(v, F, outer_prev.s)
        s2 = do2.update(v, F, u_prev)
        inner_k = inner.step(t, z, v, F, outer_prev, s2_prev if use_do else 0.0)
        u = inner_k.u
        for name, x in (('t', t), ('z', z), ('v', v), ('F', F), ('z_d', ref.z_d), ('u', u),
                        ('alpha2', outer_k.alpha2), ('alpha2_dot', outer_k.alpha2_dot),
                        ('s', outer_k.s), ('e1', outer_k.e1), ('e3', inner_k.e3),
                        ('sigma1_hat', s1), ('sigma2_hat', s2), ('sigma1', tr.sigma1),
                        ('sigma2', tr.sigma2), ('cf', tr.cf), ('p_l', tr.p_l),
                        ('wa_norm', inner_k.wa_norm), ('wc_norm', inner_k.wc_norm)):
            rec[name][k] = x
        plant.step(u, Ts)
        outer_prev, s1_prev, s2_prev, u_prev = outer_k, s1, s2, u
    return SimResult(controller, scenario, rec)
