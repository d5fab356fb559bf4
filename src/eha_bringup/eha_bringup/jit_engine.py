"""The in-process closed loop (eha_bringup.engine) compiled into one numba kernel: the fast
path for metrics (``eha sim``, ``eha sweep``, ``eha tune``), 4-6 times faster than
the Python loop (a 30 s run in about 0.3 s: python bench/bench_core.py).

The same run, not a second model: the kernel calls the cores' own law functions (each
``@jitable``: plain Python in the nodes and the engine, compiled here), the plant's RK4 kernel,
the realism stages' functions and the observers' update functions, with the parameter values
the engine resolves (``engine.prepare``) and the data flow of docs/architecture.md section 2
(step k: plant sample, every downstream block from y_k and the outputs of k-1, plant advance).
The realism noise is drawn up front from the plant's seeded generator, in the draw order of
``realism.Sensors`` (one generator, the same samples). Tests: every output equals
``engine.run_in_process`` bit for bit for every controller in both profiles
(test/core/test_jit_engine.py).

What the kernel does not cover runs on the Python engine (``run`` falls back; ``unsupported``
says why): a controller whose laws have no code in ``OUTER_LAWS`` / ``INNER_LAWS`` (a plugin:
add its law functions there to make it fast), and a scheduled actuator or sensor fault (their
onsets: ``eha_plant.faults``). The fault monitor only reads, so its absence changes nothing.
Outputs: t, z_d, z_true, u (the metrics, ``eha tune``'s bounds).
"""

import math
from collections import namedtuple
from dataclasses import fields
from functools import lru_cache

import numpy as np
from eha_common.registry import FAULT_TYPES
from eha_common.registry import controller as controller_entry
from eha_controller.actor_critic import ActorCriticInner, actor_critic_law
from eha_controller.baselines import (
    BSMCDOInner,
    BSMCDOOuter,
    DBCInner,
    DBCOuter,
    bsmcdo_inner,
    bsmcdo_outer,
    dbc_inner,
    dbc_outer,
)
from eha_controller.gain_params import gains_from
from eha_controller.gains import ControllerGains
from eha_controller.manifold import remark3_coefficients
from eha_controller.ntsmc import NTSMCOuter, ntsmc_law
from eha_controller.trajectory import make_trajectory
from eha_observers.matched import matched_drive
from eha_observers.mismatched import mismatched_drive
from eha_observers.zoh_observer import zoh_chi, zoh_estimate
from eha_plant.block import disturbance_from, fault_from
from eha_plant.jit import njit
from eha_plant.model_params import plant_parameters
from eha_plant.parameters import PlantParameters
from eha_plant.plant import _rk4
from eha_plant.realism import (
    Sensors,
    encoder,
    measured_force,
    sensor_stages,
    valve_matrices,
    valve_step,
    velocity_from_position,
)

from eha_bringup.engine import SimResult, prepare

#: law codes of the kernel, by core class (a class not listed runs on the Python engine)
OUTER_LAWS = {NTSMCOuter: 0, DBCOuter: 1, BSMCDOOuter: 2}
INNER_LAWS = {ActorCriticInner: 0, DBCInner: 1, BSMCDOInner: 2}

Gains = namedtuple('Gains', [f.name for f in fields(ControllerGains)])
Params = namedtuple('Params', [f.name for f in fields(PlantParameters)])


def _gains(g):
    """The gains as a namedtuple the kernel can read, floats as floats (one compiled type)."""
    return Gains(*(float(getattr(g, f.name)) if f.type in (float, 'float')
                   else getattr(g, f.name) for f in fields(ControllerGains)))


def _params(p):
    return Params(*(float(getattr(p, name)) for name in Params._fields))


@njit(cache=True)
def _kernel(n, ts, outer_law, inner_law, uses_obs,
            pp, dist, leak, substeps, u_max, z0,
            valve_gain, vad, vbd, vcm, vdm,
            sensing, zq, zn, v_from_z, va, p_sensors, pn, pq, s_a, s_ps, noise,
            ref, go, po, k1s, k2s, gi, pin,
            a1, b1, kap1, p1, a2, b2, kap2, p2,
            wa, wc, centres, z_out, u_out):
    """Run n steps; fills z_out (true z_k) and u_out (u_k); returns the first step whose
    command or next state is not finite, or -1."""
    z, v, F = z0, 0.0, 0.0
    t_plant = 0.0
    h = ts / substeps
    sig1 = sig2 = alpha2 = alpha2_dot = s_prev = u_prev = 0.0     # outputs of step k-1
    chi1 = chi2 = vp = Fp = 0.0
    zm_prev = v_f = 0.0
    xv = np.zeros(vad.shape[0])
    for k in range(n):
        z_out[k] = z
        # plant sample: y_k through the sensor stages (realism.Sensors)
        zm, vm, Fm = z, v, F
        if sensing:
            j = 0
            nz = 0.0
            if zn > 0.0:
                nz = noise[k, j]
                j += 1
            zm = encoder(z, zn, nz, zq)
            if v_from_z:
                v_f = velocity_from_position(zm, zm_prev, k > 0, v_f, va, ts)
                zm_prev = zm
                vm = v_f
            n1 = n2 = 0.0
            if pn > 0.0 and p_sensors >= 1:
                n1 = noise[k, j]
                if p_sensors == 2:
                    n2 = noise[k, j + 1]
            Fm = measured_force(F, s_a, s_ps, p_sensors, pn, pq, n1, n2)
        # observers (eq. 13: x = m v, input s_k-1; eq. 20: x = F, input u_k-1)
        if k == 0:
            chi1 = -kap1 * (p1.m * vm)
            chi2 = -kap2 * Fm
        else:
            chi1 = zoh_chi(a1, b1, chi1, mismatched_drive(kap1, p1, vp, Fp, s_prev))
            chi2 = zoh_chi(a2, b2, chi2, matched_drive(kap2, p2, vp, Fp, vm, Fm, u_prev))
        est1 = zoh_estimate(chi1, kap1, p1.m * vm)
        est2 = zoh_estimate(chi2, kap2, Fm)
        vp, Fp = vm, Fm
        d1 = sig1 if uses_obs else 0.0
        d2 = sig2 if uses_obs else 0.0
        # position loop: from y_k, r_k and sigma1_hat_k-1
        zd, zd1, zd2, zd3 = ref[k, 0], ref[k, 1], ref[k, 2], ref[k, 3]
        if outer_law == 0:
            na2, na2d, ns, _e1 = ntsmc_law(go, po, k1s, k2s, zm, vm, Fm, d1, zd, zd1, zd2, zd3)
        elif outer_law == 1:
            na2, na2d, ns, _e1 = dbc_outer(go, po, zm, vm, Fm, zd, zd1, zd2, zd3)
        else:
            na2, na2d, ns, _e1 = bsmcdo_outer(go, po, zm, vm, Fm, d1, zd, zd1, zd2, zd3)
        # force loop: from y_k, the position loop's output of k-1 and sigma2_hat_k-1
        if inner_law == 0:
            u, _e3, wa, wc = actor_critic_law(gi, pin, ts, zm, vm, Fm, d2, alpha2, alpha2_dot,
                                              wa, wc, centres)
        elif inner_law == 1:
            u, _e3 = dbc_inner(gi, pin, vm, Fm, alpha2, alpha2_dot, s_prev)
        else:
            u, _e3 = bsmcdo_inner(gi, pin, vm, Fm, d2, alpha2, alpha2_dot, s_prev)
        u_out[k] = u
        if not math.isfinite(u):
            return k
        sig1, sig2, alpha2, alpha2_dot, s_prev, u_prev = est1, est2, na2, na2d, ns, u
        # plant advance (block.PlantCore.advance): clamp, actuator stages, RK4
        ua = u
        if abs(ua) > u_max:
            ua = math.copysign(u_max, ua)
        if valve_gain != 1.0:
            ua = ua * valve_gain
        if vad.shape[0] > 0:
            ua, xv = valve_step(vad, vbd, vcm, vdm, xv, ua)
        z, v, F = _rk4(z, v, F, ua, t_plant, h, substeps, pp.beta_e, pp.ks, pp.kb, pp.m,
                       pp.A, pp.Ps, pp.Vc, pp.C0, dist[0], dist[1], dist[2], dist[3], dist[4],
                       leak[0], leak[1], leak[2], leak[3])
        if not (math.isfinite(z) and math.isfinite(v) and math.isfinite(F)):
            return k
        t_next = t_plant + ts
        nsec = round(t_next * 1e9)
        t_plant = nsec / 1e9 if abs(t_next * 1e9 - nsec) < 1e-3 else t_next
    return -1


@lru_cache(maxsize=8)
def _reference(name, n, ts):
    """(n, 4) z_d and its derivatives at t_k = k Ts, by the position loop's trajectory (read
    only: a sweep's runs share it)."""
    trajectory = make_trajectory(name)
    ref = np.array([tuple(trajectory(k * ts)) for k in range(n)], dtype=float).reshape(n, 4)
    ref.setflags(write=False)
    return ref


def unsupported(controller, values):
    """Why the kernel cannot run this (a sentence), or None."""
    outer, inner = controller_entry(controller).classes()
    if outer not in OUTER_LAWS or inner not in INNER_LAWS:
        return f'controller {controller!r} has no law in jit_engine.OUTER_LAWS/INNER_LAWS'
    plant = values['plant']
    for f in FAULT_TYPES.values():
        if f.stage != 'flow' and plant[f.param('t0')] >= 0:
            return f'fault {f.name} is scheduled (the kernel has no fault stages)'
    return None


def _kernel_args(controller, values, n, ts):
    plant = values['plant']
    entry = controller_entry(controller)
    outer_cls, inner_cls = entry.classes()
    pl, fl = values['position_loop'], values['force_loop']
    o1, o2 = values['mismatched_observer'], values['matched_observer']
    go, gi = gains_from(pl), gains_from(fl)
    k1s, k2s = remark3_coefficients(float(go.eta_s), float(go.nu))
    # sensors: the stage the plant would build, its noise drawn up front in its order
    stages = sensor_stages(plant, ts, None)
    sens = stages[0] if stages else None
    draws = sens.draws() if isinstance(sens, Sensors) else 0
    noise = np.random.default_rng(plant['seed']).standard_normal((n, draws))
    order = plant.get('realism.valve_order', 0)
    if order:
        vad, vbd, vcm, vdm = valve_matrices(order, plant['realism.valve_bandwidth'],
                                            plant['realism.valve_damping'], ts)
        vad, vbd, vcm = (np.ascontiguousarray(x) for x in (vad, vbd, vcm))
        vdm = float(vdm)
    else:
        vad, vbd, vcm, vdm = np.zeros((0, 0)), np.zeros(0), np.zeros(0), 0.0
    ref = _reference(pl['trajectory'], n, float(ts))
    p1, p2 = _params(plant_parameters(o1)), _params(plant_parameters(o2))
    kap1, kap2 = float(o1['gains.kappa1']), float(o2['gains.kappa2'])
    a1, a2 = math.exp(-kap1 * ts), math.exp(-kap2 * ts)
    ac = gains_from(fl)
    centres = np.linspace(ac.centre_min, ac.centre_max, int(ac.n_nodes))
    wa = np.full(ac.n_nodes, float(ac.wa0))
    wc = np.full(ac.n_nodes, float(ac.wc0))
    s = sens
    leak = tuple(float(x) for x in fault_from(plant).kernel_args())
    dist = tuple(float(x) for x in disturbance_from(plant).kernel_args())
    return ref, (n, float(ts), OUTER_LAWS[outer_cls], INNER_LAWS[inner_cls], entry.uses_observers,
            _params(plant_parameters(plant)), dist, leak, int(plant['rk4_substeps']),
            float(plant['valve.u_max']), float(plant['initial.z']),
            float(plant.get('realism.valve_gain', 1.0)), vad, vbd, vcm, vdm,
            s is not None, float(s.zq if s else 0.0), float(s.zn if s else 0.0),
            bool(s.v_from_z if s else False), float(s.va if s else 0.0),
            int(s.p_sensors if s else 0), float(s.pn if s else 0.0),
            float(s.pq if s else 0.0), float(s.A if s else 1.0), float(s.Ps if s else 0.0),
            noise, ref, _gains(go), _params(plant_parameters(pl)), k1s, k2s, _gains(gi),
            _params(plant_parameters(fl)), a1, (1.0 - a1) / kap1, kap1, p1,
            a2, (1.0 - a2) / kap2, kap2, p2, wa, wc, centres)


def run(controller, scenario, gains=None, duration=None, params=None, sections=(),
        fallback=True):
    """SimResult (t, z_d, z_true, u) of one run; FloatingPointError if it diverges. A run the
    kernel does not cover goes to engine.run_in_process (``fallback``) or raises ValueError."""
    n, ts, values = prepare(controller, scenario, gains, duration, params, sections)
    why = unsupported(controller, values)
    if why is not None:
        if not fallback:
            raise ValueError(why)
        from eha_bringup.engine import run_in_process
        return run_in_process(controller, scenario, gains, duration, params, sections)
    ref, args = _kernel_args(controller, values, n, ts)
    z_out, u_out = np.empty(n), np.empty(n)
    bad = _kernel(*args, z_out, u_out)
    if bad >= 0:
        raise FloatingPointError(f'{controller}: the closed loop diverged at step {bad} '
                                 f'(t = {bad * ts:.3f} s)')
    return SimResult(controller, scenario, {'t': np.arange(n) * ts, 'z_d': ref[:, 0].copy(),
                                            'z_true': z_out, 'u': u_out})
