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

Every plant stage has its code here: the realism and bench stages (delay, DAC, valve input
nonlinearity, gain, spool; sensors with offsets and gain errors; the bench forces inside the
integrator, ``plant._rk4x``) and every staged fault type scheduled through the plant rows
``faults.<type>.*`` (``eha_plant.faults.kernel_config``: onsets, clearing, rates, modes).
What the kernel does not cover runs on the Python engine (``run`` falls back; ``unsupported``
says why): a controller whose laws have no code in ``OUTER_LAWS`` / ``INNER_LAWS`` (a plugin:
add its law functions there to make it fast). The fault monitor only reads: the kernel
records what it reads (y_k, sigma1_hat, sigma2_hat, u) and ``run(..., monitor=True)`` runs it
compiled over those arrays afterwards (eha_observers.monitor.run_monitor, the same step
functions as the node's core). Outputs: t, z_d, z_true, u (the metrics, ``eha tune``'s bounds).
"""

import math
import os
from collections import namedtuple
from dataclasses import fields
from functools import lru_cache
from pathlib import Path

import numpy as np
from eha_common.registry import controller as controller_entry
from eha_controller.actor_critic import ActorCriticInner, actor_critic_law
from eha_controller.adrc import ADRCOuter, adrc_outer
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
from eha_controller.gains import ControllerGains
from eha_controller.ntsmc import NTSMCOuter, ntsmc_law
from eha_controller.pidff import PIDFFInner, PIDFFOuter, pi_force_inner, pidff_outer
from eha_controller.trajectory import make_trajectory
from eha_observers.matched import matched_drive
from eha_observers.mismatched import mismatched_drive
from eha_observers.zoh_observer import zoh_chi, zoh_estimate
from eha_plant.block import valve_clamp
from eha_plant.fault import profile_level, profile_on
from eha_plant.faults import kernel_config as fault_kernel_config
from eha_plant.faults import loe_rho, pressure_reading
from eha_plant.jit import SOURCE_CACHE, njit
from eha_plant.parameters import PlantParameters
from eha_plant.plant import NO_MECHANICS, _rk4, _rk4x, next_time
from eha_plant.realism import (
    DAC,
    ComputeDelay,
    Sensors,
    ServoValve,
    ValveGain,
    ValveInput,
    quantise,
    sense,
    valve_input,
    valve_step,
)

from eha_bringup.engine import SimResult, prepare
from eha_common import blocks

#: law codes of the kernel, by core class (a class not listed runs on the Python engine)
OUTER_LAWS = {NTSMCOuter: 0, DBCOuter: 1, BSMCDOOuter: 2, PIDFFOuter: 3, ADRCOuter: 4}
INNER_LAWS = {ActorCriticInner: 0, DBCInner: 1, BSMCDOInner: 2, PIDFFInner: 3}

Gains = namedtuple('Gains', [f.name for f in fields(ControllerGains)])
Params = namedtuple('Params', [f.name for f in fields(PlantParameters)])


def _gains(g):
    """The gains as a namedtuple the kernel can read, floats as floats (one compiled type)."""
    return Gains(*(float(getattr(g, f.name)) if f.type in (float, 'float')
                   else getattr(g, f.name) for f in fields(ControllerGains)))


#: the sensor configuration of a plant without a sensor stage (the kernel skips it)
_NO_SENSORS = (0.0, 0.0, False, 0.0, 0, 0.0, 0.0, 1.0, 0.0, 1e-3, 1.0, 0.0, 1.0, 0.0)


def _params(p):
    return Params(*(float(getattr(p, name)) for name in Params._fields))


@njit(cache=True)
def _kernel(n, ts, outer_law, inner_law, uses_obs,
            pp, dist, leak, substeps, u_max, x0,
            valve_gain, vad, vbd, vcm, vdm,
            sensing, sensor_config, noise, act, vin, mech_on, mech, fcfg,
            ref, go, po, k1s, k2s, gi, pin,
            a1, b1, kap1, p1, a2, b2, kap2, p2,
            wa, wc, centres, law_state, z_out, u_out, y_out, est_out):
    """Run n steps; fills z_out (true z_k), u_out (u_k), y_out (n, 3: the measured y_k) and
    est_out (n, 2: sigma1_hat_k, sigma2_hat_k; what the fault monitor reads, lagged, in
    eha_observers.monitor.run_monitor); returns the first step whose command or next state
    is not finite, or -1."""
    z, v, F = x0
    t_plant = 0.0
    h = ts / substeps
    sig1 = sig2 = alpha2 = alpha2_dot = s_prev = u_prev = 0.0     # outputs of step k-1
    chi1 = chi2 = vp = Fp = 0.0
    zm_prev = v_f = 0.0
    xv = np.zeros(vad.shape[0])
    # the laws' own states (pidff: xi; adrc: LESO x1..x3; PI force loop: xi3)
    xo0, xo1, xo2, xi0 = law_state[0], law_state[1], law_state[2], law_state[3]
    delay, dac_q, vin_on = act
    u_held = y_play = 0.0                      # ComputeDelay, ValveInput states
    ps_on, pp_on = fcfg[2, 0] >= 0.0, fcfg[3, 0] >= 0.0
    ps_last = ps_held = 0.0                    # PositionSensorFault: last, held
    ps_has_last = ps_has_held = False
    for k in range(n):
        z_out[k] = z
        # plant sample: y_k through the sensor stages (realism.Sensors, then the faults)
        zm, vm, Fm = z, v, F
        if sensing:
            zm, vm, Fm, v_f = sense(z, v, F, noise[k], sensor_config, zm_prev, k > 0, v_f)
            zm_prev = zm
        if ps_on or pp_on:
            tk = k * ts
            if ps_on:                          # faults.PositionSensorFault
                c = fcfg[2]
                if profile_on(tk, c[0], c[1]):
                    if c[3] == 0.0:
                        zm = zm + c[4] * profile_level(tk, c[0], c[1], c[2])
                    elif c[3] == 1.0:
                        zm = zm + c[5] * (tk - c[0])
                    else:
                        if not ps_has_held:
                            ps_held = ps_last if ps_has_last else zm
                            ps_has_held = True
                        zm = ps_held
                else:
                    ps_has_held = False
                ps_last, ps_has_last = zm, True
            if pp_on:                          # faults.PressureSensorFault
                c = fcfg[3]
                Fm = pressure_reading(Fm, c[3] == 1.0, c[6], c[4], c[5],
                                      profile_level(tk, c[0], c[1], c[2]))
        # observers (eq. 13: x = m v, input s_k-1; eq. 20: x = F, input u_k-1)
        if k == 0:
            chi1 = -kap1 * (p1.m * vm)
            chi2 = -kap2 * Fm
        else:
            chi1 = zoh_chi(a1, b1, chi1, mismatched_drive(kap1, p1, vp, Fp, s_prev))
            chi2 = zoh_chi(a2, b2, chi2, matched_drive(kap2, p2, vp, Fp, vm, Fm, u_prev))
        est1 = zoh_estimate(chi1, kap1, p1.m * vm)
        est2 = zoh_estimate(chi2, kap2, Fm)
        y_out[k, 0] = zm
        y_out[k, 1] = vm
        y_out[k, 2] = Fm
        est_out[k, 0] = est1
        est_out[k, 1] = est2
        vp, Fp = vm, Fm
        d1 = sig1 if uses_obs else 0.0
        d2 = sig2 if uses_obs else 0.0
        # position loop: from y_k, r_k and sigma1_hat_k-1
        zd, zd1, zd2, zd3 = ref[k, 0], ref[k, 1], ref[k, 2], ref[k, 3]
        if outer_law == 0:
            na2, na2d, ns, _e1 = ntsmc_law(go, po, k1s, k2s, zm, vm, Fm, d1, zd, zd1, zd2, zd3)
        elif outer_law == 1:
            na2, na2d, ns, _e1 = dbc_outer(go, po, zm, vm, Fm, zd, zd1, zd2, zd3)
        elif outer_law == 2:
            na2, na2d, ns, _e1 = bsmcdo_outer(go, po, zm, vm, Fm, d1, zd, zd1, zd2, zd3)
        elif outer_law == 3:
            na2, na2d, ns, _e1, xo0 = pidff_outer(go, po, ts, xo0, zm, vm, Fm,
                                                 zd, zd1, zd2, zd3)
        else:
            na2, na2d, ns, _e1, xo0, xo1, xo2 = adrc_outer(go, po, ts, k == 0, xo0, xo1, xo2,
                                                           zm, zd, zd1, zd2, zd3)
        # force loop: from y_k, the position loop's output of k-1 and sigma2_hat_k-1
        if inner_law == 0:
            u, _e3, wa, wc = actor_critic_law(gi, pin, ts, zm, vm, Fm, d2, alpha2, alpha2_dot,
                                              wa, wc, centres)
        elif inner_law == 1:
            u, _e3 = dbc_inner(gi, pin, vm, Fm, alpha2, alpha2_dot, s_prev)
        elif inner_law == 2:
            u, _e3 = bsmcdo_inner(gi, pin, vm, Fm, d2, alpha2, alpha2_dot, s_prev)
        else:
            u, _e3, xi0 = pi_force_inner(gi, pin, ts, xi0, vm, Fm, alpha2, alpha2_dot)
        u_out[k] = u
        if not math.isfinite(u):
            return k
        sig1, sig2, alpha2, alpha2_dot, s_prev, u_prev = est1, est2, na2, na2d, ns, u
        # plant advance (block.PlantCore.advance): clamp, actuator stages (realism's, then
        # the faults'), RK4
        ua = valve_clamp(u, u_max)
        if delay:
            ua, u_held = u_held, ua
        if dac_q > 0.0:
            ua = quantise(ua, dac_q)
        if vin_on:
            ua, y_play = valve_input(ua, vin, y_play)
        if valve_gain != 1.0:
            ua = ua * valve_gain
        if vad.shape[0] > 0:
            ua, xv = valve_step(vad, vbd, vcm, vdm, xv, ua)
        if fcfg[0, 0] >= 0.0:                  # faults.ValveLOE
            c = fcfg[0]
            ua = loe_rho(c[4], profile_level(t_plant, c[0], c[1], c[2])) * ua
        if fcfg[1, 0] >= 0.0:                  # faults.ValveBias
            c = fcfg[1]
            ua = ua + c[4] * profile_level(t_plant, c[0], c[1], c[2])
        if mech_on:
            z, v, F = _rk4x(z, v, F, ua, t_plant, h, substeps, pp.beta_e, pp.ks, pp.kb,
                            pp.m, pp.A, pp.Ps, pp.Vc, pp.C0, dist[0], dist[1], dist[2],
                            dist[3], dist[4], leak[0], leak[1], leak[2], leak[3], mech)
        else:
            z, v, F = _rk4(z, v, F, ua, t_plant, h, substeps, pp.beta_e, pp.ks, pp.kb, pp.m,
                           pp.A, pp.Ps, pp.Vc, pp.C0, dist[0], dist[1], dist[2], dist[3],
                           dist[4], leak[0], leak[1], leak[2], leak[3])
        if not (math.isfinite(z) and math.isfinite(v) and math.isfinite(F)):
            return k
        t_plant = next_time(t_plant, ts)
    return -1


@lru_cache(maxsize=8)
def reference(name, n, ts):
    """(n, 4) z_d and its first three derivatives [m, m/s, m/s^2, m/s^3] at t_k = k Ts, by
    the position loop's trajectory (read only: a sweep's runs share it). Computed once per
    source state (30 s: 0.06-0.1 s of Python) and kept beside the kernels in
    ``eha_plant.jit.SOURCE_CACHE``, whose name changes with trajectory.py."""
    path = None
    if SOURCE_CACHE is not None:
        path = Path(SOURCE_CACHE) / f'reference-{name}-{n}-{float(ts).hex()}.npy'
        try:
            ref = np.load(path, allow_pickle=False)
            if ref.shape == (n, 4) and ref.dtype == np.float64:
                ref.setflags(write=False)
                return ref
        except (OSError, ValueError):
            pass
    trajectory = make_trajectory(name)
    ref = np.array([tuple(trajectory(k * ts)) for k in range(n)], dtype=float).reshape(n, 4)
    ref.setflags(write=False)
    if path is not None:
        tmp = path.with_name(f'{path.name}.{os.getpid()}.tmp')
        try:
            with open(tmp, 'wb') as f:
                np.save(f, ref, allow_pickle=False)
            os.replace(tmp, path)           # whole or absent for a concurrent reader
        except OSError:
            tmp.unlink(missing_ok=True)
    return ref


def unsupported(controller, values):
    """Why the kernel cannot run this (a sentence), or None."""
    outer, inner = controller_entry(controller).classes()
    if outer not in OUTER_LAWS or inner not in INNER_LAWS:
        return f'controller {controller!r} has no law in jit_engine.OUTER_LAWS/INNER_LAWS'
    return None


def _kernel_args(values, n, ts):
    """(reference, kernel arguments) read off the cores the engine builds from ``values``
    (the same gains, nominal models, observer coefficients, stages and seeded generator)."""
    cores = {b.name: b.make_core(values[b.name], ts) for b in blocks.BLOCKS}
    plant = cores['plant']
    pos, force = cores['position_loop'], cores['force_loop']
    obs1, obs2 = cores['mismatched_observer'].observer, cores['matched_observer'].observer
    actuator = {type(st): st for st in plant.actuator.stages}
    gain = actuator[ValveGain].gain if ValveGain in actuator else 1.0
    valve = actuator.get(ServoValve)
    if valve is not None:
        vad, vbd, vcm = (np.ascontiguousarray(x) for x in (valve.ad, valve.bd, valve.cm))
        vdm = float(valve.dm)
    else:
        vad, vbd, vcm, vdm = np.zeros((0, 0)), np.zeros(0), np.zeros(0), 0.0
    known = (ValveGain, ServoValve, ComputeDelay, DAC, ValveInput)
    extra = [type(st).__name__ for st in plant.actuator.stages
             if not isinstance(st, known) and not getattr(st, 'TYPE', '')]
    extra += [type(st).__name__ for st in plant.sensor.stages
              if not isinstance(st, Sensors) and not getattr(st, 'TYPE', '')]
    if extra:
        raise ValueError(f'the kernel has no code for the plant stages {extra}')
    vin_stage = actuator.get(ValveInput)
    act = (ComputeDelay in actuator, float(actuator[DAC].quantum) if DAC in actuator else 0.0,
           vin_stage is not None)
    vin = vin_stage.config if vin_stage is not None else (0.0, 0.0, 0.0)
    mech = plant.mechanics
    fcfg = fault_kernel_config(plant.fault_stages)
    sensors = [st for st in plant.sensor.stages if isinstance(st, Sensors)]
    sens = sensors[0] if sensors else None
    # the plant's own generator, drawn up front in the sensor stage's order
    noise = plant.rng.standard_normal((n, sens.draws() if sens else 0))
    ref = reference(pos.trajectory.name, n, float(ts))
    outer, inner = pos.law, force.law
    mf = outer.manifold if isinstance(outer, NTSMCOuter) else None
    k1s, k2s = (mf.k1s, mf.k2s) if mf else (0.0, 0.0)
    centres = getattr(inner, 'centres', np.zeros(1))
    wa = np.array(getattr(inner, 'wa', centres), dtype=float)
    wc = np.array(getattr(inner, 'wc', centres), dtype=float)
    eha = plant.plant
    xo = getattr(outer, 'x', (getattr(outer, 'xi', 0.0), 0.0, 0.0))
    law_state = np.array([*xo, getattr(inner, 'xi3', 0.0)], dtype=float)
    return ref, (n, float(ts), OUTER_LAWS[type(outer)], INNER_LAWS[type(inner)],
                 pos.uses_observers, _params(eha.params),
                 tuple(float(x) for x in eha.disturbance.kernel_args()),
                 tuple(float(x) for x in plant.fault.kernel_args()), eha.substeps,
                 float(plant.u_max), tuple(float(x) for x in eha.state), float(gain),
                 vad, vbd, vcm, vdm,
                 sens is not None, sens.config() if sens else _NO_SENSORS, noise, act, vin,
                 mech is not None, mech if mech is not None else NO_MECHANICS, fcfg, ref,
                 _gains(outer.gains), _params(outer.params), float(k1s), float(k2s),
                 _gains(inner.gains), _params(inner.params),
                 obs1._a, obs1._b, obs1.kappa, _params(obs1.params),
                 obs2._a, obs2._b, obs2.kappa, _params(obs2.params), wa, wc,
                 np.ascontiguousarray(centres, dtype=float), law_state)


def run(controller, scenario, gains=None, duration=None, params=None, sections=(),
        fallback=True, monitor=False):
    """SimResult (t, z_d, z_true, u; with ``monitor`` also the measured z, v, F, sigma1_hat,
    sigma2_hat and the fault monitor's outputs, eha_observers.monitor.run_monitor) of one
    run; FloatingPointError if it diverges. A run the kernel does not cover goes to
    engine.run_in_process (``fallback``, every output) or raises ValueError."""
    n, ts, values = prepare(controller, scenario, gains, duration, params, sections)
    why = unsupported(controller, values)
    if why is not None:
        if not fallback:
            raise ValueError(why)
        from eha_bringup.engine import run_in_process
        return run_in_process(controller, scenario, gains, duration, params, sections)
    ref, args = _kernel_args(values, n, ts)
    z_out, u_out = np.empty(n), np.empty(n)
    y_out, est_out = np.empty((n, 3)), np.empty((n, 2))
    bad = _kernel(*args, z_out, u_out, y_out, est_out)
    if bad >= 0:
        raise FloatingPointError(f'{controller}: the closed loop diverged at step {bad} '
                                 f'(t = {bad * ts:.3f} s)')
    t = np.arange(n) * ts
    data = {'t': t, 'z_d': ref[:, 0].copy(), 'z_true': z_out, 'u': u_out}
    if monitor:
        from eha_observers.monitor import run_monitor
        data.update(z=y_out[:, 0], v=y_out[:, 1], F=y_out[:, 2], sigma1_hat=est_out[:, 0],
                    sigma2_hat=est_out[:, 1])
        out = run_monitor(values['fault_monitor'], ts, t, data['z'], data['v'], data['F'],
                          data['sigma1_hat'], data['sigma2_hat'], u_out)
        data.update(out)
    return SimResult(controller, scenario, data)
