"""Controller gains: Section 4.1 of the paper, Remark 3, the NN configuration and the choices
the paper leaves open (each documented in docs/paper-mapping.md).
"""

import dataclasses
import math
from collections.abc import Iterable
from dataclasses import dataclass
from typing import Any

from eha_observers.gains import KAPPA1, KAPPA2

#: update laws of the force loop's networks (``ac_law``): see
#: :mod:`eha_controller.actor_critic` for the equations and the reason for ``tracking``
AC_LAWS = ('printed', 'tracking')


def split_assignment(pair: str) -> tuple[str, str]:
    """('NAME', 'VALUE') of a 'NAME=VALUE' string (CLI --set); ValueError otherwise."""
    name, sep, text = pair.partition('=')
    name = name.strip()
    if not sep or not name:
        raise ValueError(f'--set expects NAME=VALUE, got {pair!r}')
    return name, text.strip()


@dataclass(frozen=True)
class ControllerGains:
    # Position loop, eq. (11), (15) (Section 4.1).
    k1: float = 50.0  # switching gain [N]
    gamma1: float = 20.0  # exponential reaching gain [1/s]
    gamma2: float = 1.5  # power reaching gain
    eta: float = 10.0  # manifold gain
    lam: float = 3.0 / 5.0  # lambda = lambda1/lambda2 = 3/5
    theta: float = 0.5  # power of the reaching term sig(s)^theta (not given: 0 < theta < 1)
    # Remark 3 (nonsingular switch): quadratic branch for |e1| <= eta_s.
    eta_s: float = 1e-5  # [m]
    nu: float = 3.0 / 5.0  # nu = lambda makes phi(e1) C^1 at |e1| = eta_s
    s_floor: float = 1e-2  # |s| floor in d/dt sig(s)^theta for alpha2_dot [N]
    # Force loop, eq. (31)-(34).
    k3: float = 25.0  # [1/s]
    beta_a: float = 5.5
    beta_c: float = 23.0
    # Disturbance observers, eq. (13), (20): their gains belong to eha_observers.gains.
    kappa1: float = KAPPA1  # [1/s]
    kappa2: float = KAPPA2  # [1/s]
    # RBF networks: one node count for actor and critic (eq. 34 subtracts their weights).
    n_nodes: int = 25
    centre_min: float = -2.5
    centre_max: float = 2.5
    width: float = 0.5
    wc0: float = 0.04
    wa0: float = 4.0
    # NN input normalisation: x_in = [z / z_scale, v / v_scale, e3 / e3_scale].
    z_scale: float = 0.02  # [m]
    v_scale: float = 0.05  # [m/s]
    e3_scale: float = 10.0  # [N]
    use_actor_critic: bool = True
    # 'printed': eq. (32), (34) as printed; 'tracking': (34) + (beta_e3 / 2) h e3, the term
    # that cancels the e3-weight cross term of the Lyapunov function (40) (actor_critic.py).
    ac_law: str = 'printed'
    beta_e3: float = 1.0  # learning rate of the e3 term of ac_law 'tracking' [1/(N s^2)]
    alpha2_feedforward: bool = False  # add alpha2_dot in eq. (33); off: measured (ablation)
    u_max: float = 10.0  # valve input saturation [V]
    # pidff (eha_controller.pidff): PID position loop with feedforward, in force units.
    pid_kp: float = 1.35e5  # [N/m]  (defaults: poles at -100 rad/s, 3 m w^2)
    pid_ki: float = 4.5e6  # [N/(m s)]  (m w^3; 0: PD)
    pid_kd: float = 1350.0  # [N s/m]  (3 m w)
    # PI force loop of pidff and adrc (eha_controller.pidff).
    kf: float = 400.0  # proportional gain [1/s]
    kf_i: float = 100.0  # integral gain [1/s^2] (0: P force loop)
    kf_flow: float = 1.0  # fraction of the flow compensation -f3 (1: full; < 1: partial)
    # adrc (eha_controller.adrc): bandwidth parametrisation (Gao 2003).
    adrc_wo: float = 300.0  # LESO bandwidth w_o [rad/s] (w_o Ts < 1)
    adrc_wc: float = 50.0  # controller bandwidth w_c [rad/s]: kp = w_c^2, kd = 2 w_c

    @property
    def k2(self) -> float:
        """The baselines' second gain ("k2 = gamma1", Section 4.1)."""
        return self.gamma1

    def validate(self) -> 'ControllerGains':
        """Raise ValueError naming the offending field."""
        for f in dataclasses.fields(self):
            value = getattr(self, f.name)
            if f.type in (bool, 'bool'):
                if not isinstance(value, bool):
                    raise ValueError(f'gain {f.name} must be a bool, got {value!r}')
                continue
            if f.type in (str, 'str'):
                continue
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                raise ValueError(f'gain {f.name} must be a number, got {value!r}')
            if not math.isfinite(value):
                raise ValueError(f'gain {f.name} must be finite, got {value!r}')
        positive = ('k1', 'gamma1', 'gamma2', 'eta', 'eta_s', 's_floor', 'k3', 'beta_a',
                    'beta_c', 'kappa1', 'kappa2', 'width', 'z_scale', 'v_scale', 'e3_scale',
                    'u_max', 'adrc_wo', 'adrc_wc', 'kf')
        for name in positive:
            if getattr(self, name) <= 0.0:
                raise ValueError(f'gain {name} must be > 0, got {getattr(self, name)!r}')
        for name in ('lam', 'theta', 'nu'):
            if not 0.0 < getattr(self, name) < 1.0:
                raise ValueError(f'gain {name} must lie in (0, 1), got {getattr(self, name)!r}')
        if self.ac_law not in AC_LAWS:
            raise ValueError(f'gain ac_law must be one of {list(AC_LAWS)}, '
                             f'got {self.ac_law!r}')
        for name in ('beta_e3', 'pid_kp', 'pid_ki', 'pid_kd', 'kf_i', 'kf_flow'):
            if getattr(self, name) < 0.0:
                raise ValueError(f'gain {name} must be >= 0, got {getattr(self, name)!r}')
        if not isinstance(self.n_nodes, int) or self.n_nodes < 1:
            raise ValueError(f'gain n_nodes must be an integer >= 1, got {self.n_nodes!r}')
        if not self.centre_min <= self.centre_max:
            raise ValueError('gain centre_min must not exceed centre_max')
        return self

    def replace(self, **changes: Any) -> 'ControllerGains':
        return dataclasses.replace(self, **changes).validate()

    def with_overrides(self, pairs: Iterable[str]) -> 'ControllerGains':
        """Apply 'NAME=VALUE' strings (CLI --set); raises ValueError for bad names/values."""
        types = {f.name: f.type for f in dataclasses.fields(self)}
        changes: dict[str, Any] = {}
        for pair in pairs:
            name, text = split_assignment(pair)
            if name not in types:
                raise ValueError(f'unknown gain {name!r}')
            kind = types[name]
            text = text.strip()
            if kind in (bool, 'bool'):
                low = text.lower()
                if low in ('1', 'true', 'yes', 'on'):
                    changes[name] = True
                elif low in ('0', 'false', 'no', 'off'):
                    changes[name] = False
                else:
                    raise ValueError(f'gain {name} expects a boolean, got {text!r}')
            elif kind in (str, 'str'):
                changes[name] = text
            elif kind in (int, 'int'):
                try:
                    changes[name] = int(text)
                except ValueError:
                    raise ValueError(f'gain {name} expects an integer, got {text!r}') from None
            else:
                try:
                    changes[name] = float(text)
                except ValueError:
                    raise ValueError(f'gain {name} expects a number, got {text!r}') from None
        return self.replace(**changes)
