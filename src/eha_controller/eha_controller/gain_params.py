"""Parameter rows for :class:`~eha_controller.gains.ControllerGains` (``gains.<field>``).

Each gain is declared on exactly the block that uses it (``OWNER``): the position loop owns the
outer gains, the force loop the inner ones, each observer its kappa (eha_observers.gains).
Pure data (no ROS).
"""

import dataclasses
from collections.abc import Mapping
from typing import Any

from eha_common.params import ParamSpec
from eha_observers.gains import OWNER as OBSERVER

from eha_controller.gains import AC_LAWS, ControllerGains

_DESCRIPTIONS = {
    'k1': 'Switching gain k1 [N] of eq. (15); DBC: first backstepping gain [1/s].',
    'gamma1': 'Exponential reaching gain gamma1 [1/s] of eq. (15); baselines: k2 = gamma1.',
    'gamma2': 'Power reaching gain gamma2 of eq. (15).',
    'eta': 'Manifold gain eta of eq. (11).',
    'lam': 'Terminal exponent lambda = lambda1/lambda2 of eq. (11), 0 < lambda < 1.',
    'theta': 'Exponent theta of sig(s)^theta in eq. (15), 0 < theta < 1.',
    'eta_s': 'Remark 3: half-width [m] of the nonsingular quadratic branch around e1 = 0.',
    'nu': 'Remark 3: exponent nu of the nonsingular branch, 0 < nu < 1.',
    's_floor': 'Floor on |s| in d/dt sig(s)^theta when computing alpha2_dot.',
    'k3': 'Force-loop gain k3 [1/s] of eq. (33).',
    'beta_a': 'Actor learning rate beta_a of eq. (34).',
    'beta_c': 'Critic learning rate beta_c of eq. (32).',
    'n_nodes': 'RBF nodes of the actor and of the critic (eq. 28-34).',
    'centre_min': 'Lowest RBF centre (normalised input units).',
    'centre_max': 'Highest RBF centre (normalised input units).',
    'width': 'RBF width b (normalised input units).',
    'wc0': 'Initial critic weights.',
    'wa0': 'Initial actor weights.',
    'z_scale': 'NN input scale for z [m].',
    'v_scale': 'NN input scale for v [m/s].',
    'e3_scale': 'NN input scale for e3 [N].',
    'use_actor_critic': 'Add the actor NN term of eq. (33) (false: ablation without it).',
    'ac_law': 'Update law of the NN weights: printed = eq. (32), (34) as printed; tracking = '
              '(34) plus (beta_e3/2) h e3 (cancels the e3 cross term of the Lyapunov function '
              '(40); see docs/paper-mapping.md section 10).',
    'beta_e3': 'Learning rate of the e3 term of ac_law tracking (1: the exact cancellation).',
    'alpha2_feedforward': 'Add the alpha2_dot feed-forward to eq. (33).',
    'u_max': 'Valve command saturation [V].',
    'pid_kp': 'pidff: proportional gain kp [N/m] of the PID position loop (desired force).',
    'pid_ki': 'pidff: integral gain ki [N/(m s)] of the PID position loop (0: PD); '
              'conditional integration at the force limit A Ps.',
    'pid_kd': 'pidff: derivative gain kd [N s/m] of the PID position loop (on e1\' = v - z_d\').',
    'kf': 'pidff, adrc: proportional gain [1/s] of the PI force loop (load-pressure feedback).',
    'kf_i': 'pidff, adrc: integral gain [1/s^2] of the PI force loop (0: P); clamping '
            'anti-windup at u_max.',
    'kf_flow': 'pidff, adrc: fraction c of the flow compensation -f3 in the PI force loop '
               '(1: full, Merritt; < 1: partial, leaves (1 - c) of the cylinder\'s velocity '
               'term as damping when the true valve gain is higher than the nominal one).',
    'adrc_wo': 'adrc: bandwidth w_o [rad/s] of the linear ESO, L = (3 w_o, 3 w_o^2, w_o^3) '
               '(Gao 2003); w_o Ts < 1.',
    'adrc_wc': 'adrc: controller bandwidth w_c [rad/s]: kp = w_c^2, kd = 2 w_c (Gao 2003).',
}

#: which block uses each gain (the block's node declares it; no other node does)
OUTER = ('k1', 'gamma1', 'gamma2', 'eta', 'lam', 'theta', 'eta_s', 'nu', 's_floor',
         'pid_kp', 'pid_ki', 'pid_kd', 'adrc_wo', 'adrc_wc')
OWNER = {f.name: ('position_loop' if f.name in OUTER else OBSERVER.get(f.name, 'force_loop'))
         for f in dataclasses.fields(ControllerGains)}

_RANGES = {'lam': (1e-6, 1.0 - 1e-6), 'theta': (1e-6, 1.0 - 1e-6), 'nu': (1e-6, 1.0 - 1e-6),
           'n_nodes': (1, 10000), 'centre_min': (-1e3, 1e3), 'centre_max': (-1e3, 1e3),
           'wc0': (-1e6, 1e6), 'wa0': (-1e6, 1e6),
           'adrc_wo': (1e-6, 1e5), 'adrc_wc': (1e-6, 1e5), 'pid_ki': (0.0, 1e12),
           'kf_flow': (0.0, 2.0)}

_CHOICES = {'ac_law': AC_LAWS}

#: structural settings: fixed for a run (they size the networks)
_READ_ONLY = {'n_nodes', 'centre_min', 'centre_max'}


def gain_specs(block: str | None = None) -> tuple[ParamSpec, ...]:
    """The ``gains.*`` rows of loop ``block`` (every loop's rows if None; the observers'
    rows are eha_observers.gains.gain_specs)."""
    defaults = ControllerGains()
    specs = []
    for f in dataclasses.fields(ControllerGains):
        if f.name in OBSERVER or (block is not None and OWNER[f.name] != block):
            continue
        value = getattr(defaults, f.name)
        lo: float | None
        hi: float | None
        lo, hi = _RANGES.get(f.name, (0.0, 1e9))
        if isinstance(value, (bool, str)):
            lo = hi = None
        specs.append(ParamSpec(f'gains.{f.name}', value,
                               _DESCRIPTIONS.get(f.name, f'Controller gain {f.name}.'),
                               min=lo, max=hi, choices=_CHOICES.get(f.name),
                               read_only=f.name in _READ_ONLY))
    return tuple(specs)


def gains_from(values: Mapping[str, Any]) -> ControllerGains:
    """Validated ControllerGains from the ``gains.*`` entries of a parameter dict (the gains
    a block does not own keep their defaults: it does not use them)."""
    return ControllerGains(**{k.split('.', 1)[1]: v for k, v in values.items()
                              if k.startswith('gains.')}).validate()
