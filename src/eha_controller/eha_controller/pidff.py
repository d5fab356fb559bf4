"""The practitioner's baseline ``pidff``: PID position control with velocity and acceleration
feedforward, cascaded over a PI force (pressure) loop with flow compensation, anti-windup
at u_max. Textbook formulation: Merritt, *Hydraulic Control Systems* (1967), ch. 8-9 (valve
controlled piston, load-pressure feedback for damping); Jelali & Kroll, *Hydraulic
Servo-systems* (2003), sections 7.3-7.5 (PID with velocity/acceleration feedforward, force
control with flow (velocity) compensation, anti-windup). docs/paper-mapping.md section 11.

Position loop (the desired force, nominal model m, kb; no observer):
    e1 = z - z_d,  e1' = v - z_d'
    alpha2* = m z_d'' + kb z_d' - kp e1 - ki xi - kd e1'      [N]
              (acceleration and velocity feedforward through the nominal mechanics)
    alpha2  = clamp(alpha2*, +-A Ps)   (the largest force the cylinder can hold, |P_L| <= Ps)
    xi_{k+1} = xi_k + Ts e1, frozen (conditional integration) while alpha2* is clamped and
               e1 would drive it further out
    alpha2_dot = m z_d''' + kb z_d'' - kp e1' - ki e1 - kd e1''  (0 while clamped),
                 e1'' = (-kb v + F) / m - z_d''
Force loop (the load-pressure feedback: Merritt's damping term, closed as a loop):
    e3 = F - alpha2
    w  = alpha2_dot - c f3(v, F) - kf e3 - kf_i xi3           [N/s]
         (-f3 = (4 beta_e A^2/Vc) v + ...: the flow compensation A v of the cylinder;
         c = kf_flow, 1 full, < 1 partial: with a true valve gain vg the loop feeds
         (vg c - 1)(4 beta_e A^2/Vc) v into the force rate, a negative damping when vg c > 1)
    u  = sat(w / g3(F, w), u_max)
    xi3_{k+1} = xi3_k + Ts e3, frozen while u is saturated and e3 would drive it further
                (clamping anti-windup at u_max)
The position loop cannot see u (the block table gives it y_k and sigma1_hat only), so its own
integrator's anti-windup acts at the force limit A Ps; the force loop's at u_max.
ki = 0 gives PD, kf_i = 0 a P force loop. OuterOutput.s carries e1' (like the DBC's e2).

The ``adrc`` controller uses this force loop too (eha_controller.adrc). The per-step
arithmetic is ``@jitable`` (the jitted closed loop calls it); the classes hold the
integrator states.
"""

from collections.abc import Iterable, Sequence
from typing import Any

from eha_plant.dynamics import f3
from eha_plant.jit import JitStep, jitable
from eha_plant.parameters import PlantParameters

from eha_controller.actor_critic import InnerOutput, input_gain, saturate
from eha_controller.gains import ControllerGains
from eha_controller.ntsmc import OUTER_FIELDS, REF, OuterOutput, check_finite, outer_inputs


@jitable
def pidff_outer(g: ControllerGains, p: PlantParameters, Ts: float, xi: float, z: float, v: float,
                F: float, zd: float, zd1: float, zd2: float,
                zd3: float) -> tuple[float, float, float, float, float]:
    """(alpha2 [N], alpha2_dot [N/s], e1' [m/s], e1 [m], xi_next [m s]) from y_k, r_k and the
    integrator state xi = sum of Ts e1 [m s]."""
    m, kb = p.m, p.kb
    e1 = z - zd
    e1d = v - zd1
    a = m * zd2 + kb * zd1 - g.pid_kp * e1 - g.pid_ki * xi - g.pid_kd * e1d
    f_lim = p.A * p.Ps
    vdot = (-kb * v + F) / m
    e1dd = vdot - zd2
    a_dot = m * zd3 + kb * zd2 - g.pid_kp * e1d - g.pid_ki * e1 - g.pid_kd * e1dd
    xi_next = xi + Ts * e1
    if a > f_lim or a < -f_lim:
        if a * e1 < 0.0:           # -ki Ts e1 would push alpha2* further out: freeze
            xi_next = xi
        a = f_lim if a > 0.0 else -f_lim
        a_dot = 0.0
    return a, a_dot, e1d, e1, xi_next


@jitable
def pi_force_inner(g: ControllerGains, p: PlantParameters, Ts: float, xi3: float, v: float,
                   F: float, alpha2: float, alpha2_dot: float) -> tuple[float, float, float]:
    """(u [V], e3 [N], xi3_next [N s]) of the PI force loop with flow compensation, from y_k,
    the position loop's (alpha2, alpha2_dot) of step k-1 and the integrator state xi3."""
    e3 = F - alpha2
    w = alpha2_dot - g.kf_flow * f3(v, F, p) - g.kf * e3 - g.kf_i * xi3
    u_raw = w / input_gain(F, w, p)
    u = saturate(u_raw, g.u_max)
    xi3_next = xi3 + Ts * e3
    if u != u_raw and e3 * w < 0.0:  # saturated, and -kf_i Ts e3 would push w further out
        xi3_next = xi3
    return u, e3, xi3_next


class StatefulLaw:
    """A law with its own integrator or observer state: validated gains, the nominal model,
    Ts [s], and ``reset()`` (the state at step 0)."""

    def __init__(self, gains: ControllerGains, params: PlantParameters, Ts: float) -> None:
        self.gains = gains.validate()
        self.params = params
        self.Ts = float(Ts)
        self.reset()

    def reset(self) -> None:
        raise NotImplementedError

    def _params(self) -> dict[str, Any]:
        """The parameters every law's jitted step reads (eha_plant.jit.JitStep)."""
        return {'gains': self.gains, 'params': self.params, 'Ts': self.Ts}


class PIDFFOuter(StatefulLaw):
    """Position loop of ``pidff``: PID + velocity/acceleration feedforward -> alpha2."""

    def reset(self) -> None:
        self.xi = 0.0              # integral of e1 [m s]

    def step(self, t: float, z: float, v: float, F: float, ref: Iterable[float],
             sigma1_hat_prev: float) -> OuterOutput:
        z, v, F, _, zd, zd1, zd2, zd3 = outer_inputs('PIDFF position loop', t, z, v, F, ref,
                                                      sigma1_hat_prev)
        a, a_dot, e1d, e1, self.xi = pidff_outer(self.gains, self.params, self.Ts, self.xi,
                                                 z, v, F, zd, zd1, zd2, zd3)
        return OuterOutput(a, a_dot, e1d, e1)

    def jit_law(self) -> JitStep:
        return JitStep(pidff_outer, ('gains', 'params', 'Ts', 'xi', 'z', 'v', 'F', *REF),
                       (*OUTER_FIELDS, 'xi'), params=self._params(), state={'xi': self.xi})


class PIDFFInner(StatefulLaw):
    """PI force loop with flow compensation and anti-windup at u_max (``pidff``, ``adrc``)."""

    def reset(self) -> None:
        self.xi3 = 0.0             # integral of e3 [N s]

    def step(self, t: float, z: float, v: float, F: float, outer_prev: Sequence[float],
             sigma2_hat_prev: float) -> InnerOutput:
        alpha2, alpha2_dot = float(outer_prev[0]), float(outer_prev[1])
        z, v, F = float(z), float(v), float(F)
        check_finite('PI force loop', t, z, v, F, float(sigma2_hat_prev), alpha2, alpha2_dot)
        u, e3, self.xi3 = pi_force_inner(self.gains, self.params, self.Ts, self.xi3, v, F,
                                         alpha2, alpha2_dot)
        return InnerOutput(u, e3, 0.0, 0.0)

    def jit_law(self) -> JitStep:
        return JitStep(pi_force_inner, ('gains', 'params', 'Ts', 'xi3', 'v', 'F', 'alpha2',
                                        'alpha2_dot'), ('u', 'e3', 'xi3'),
                       params=self._params(), state={'xi3': self.xi3})
