"""Section 4.1 gains read in other unit systems (issue #9 item 2, docs/paper-mapping.md
section 8).

A reading (cz, cF) says the printed gains act on z in units of cz * m (cz = 1e3: mm) and
produce forces in units of cF * N (cF = 1e-3: kN). Each law written in that unit system (with
m, kb and every model term converted consistently) equals the SI law with the SI gains of
:func:`si_gains`; the fractional powers are converted exactly (eta |1e3 e1|^lam / cF ...).
Pressure enters no gain (it only appears in the model terms f3, g3, which are the same physical
quantity in any consistent unit system), so a pressure unit changes nothing except through F:
F = A P_L with A in m^2 and P_L in MPa is F in MN (cF = 1e-6).

The DBC's cross-term cancellations ``- e1`` (in alpha2) and ``- e2`` (in u) have an implicit
coefficient 1 [F unit / z unit], i.e. cz / cF N/m in SI. No gain holds it, so ``dbc`` runs the
package's law (coefficient 1 N/m) and ``dbc-exact`` runs a prototype defined here (the package's
DBC with that coefficient = cz / cF; with 1 it is the package's law bit for bit).

    source tools/env.sh && python bench/units_reading.py [--duration S] [--workers 2]
        [--readings a,b,c] [--controllers dbc,bsmcdo] [--runs vfs:case1] [--ts 1e-4]
        [--json FILE]

Prints the SI gains of each reading, then a markdown table: eRMS / ea / emax (mm) per run.
"""

import argparse
import dataclasses
import json
from multiprocessing import Pool

import eha_controller.baselines as baselines
from eha_bringup.engine import run_in_process
from eha_bringup.scenarios import get_scenario
from eha_controller.actor_critic import InnerOutput, input_gain, saturate
from eha_controller.baselines import DBCInner, DBCOuter
from eha_controller.gains import ControllerGains
from eha_controller.ntsmc import OuterOutput, check_finite, ref_values
from eha_plant.dynamics import f3

#: name -> (cz, cF, description)
READINGS = {
    'a': (1.0, 1.0, 'SI (today): z m, F N'),
    'b': (1e3, 1.0, 'z mm, F N (= the consistent mm-N-MPa-t system: A[mm^2] P[MPa] = N)'),
    'c': (1e3, 1e-3, 'z mm, F kN (pressure in MPa too: no gain has a pressure unit)'),
    'e': (1e3, 1e-6, 'z mm, F = A[m^2] P_L[MPa] in MN'),
    'f': (1.0, 1e-3, 'z m, F kN'),
}
CONTROLLERS = ('dbc', 'dbc-exact', 'bsmcdo', 'proposed')
RUNS = [(t, c) for c in ('case1', 'case2') for t in ('vfs', 'ramp')]


def si_gains(controller, cz, cF):
    """SI gains equal to the Section 4.1 gains read with z in cz m and F in cF N."""
    g = ControllerGains()
    if controller in ('dbc', 'dbc-exact'):
        # x2d = z_d' - k1 e1: k1 [1/s]; alpha2 = ... - k2 e2: k2 [F/(z/s)] -> cz/cF N s/m;
        # u = (1/g3)(... - k3 e3 - e2): k3 [1/s]
        return dict(k1=g.k1, gamma1=g.gamma1 * cz / cF, k3=g.k3)
    if controller == 'bsmcdo':
        # s = m e1' + eta e1: eta [F s/z] -> cz/cF; -k1 e1': k1 [F s/z] -> cz/cF;
        # -k2 s: k2 [1/s]; u = (1/g3)(... - k3 e3 - s): k3 [1/s], the s coefficient 1/s^2
        return dict(k1=g.k1 * cz / cF, gamma1=g.gamma1, eta=g.eta * cz / cF, k3=g.k3,
                    kappa1=g.kappa1, kappa2=g.kappa2)
    if controller == 'proposed':
        # s_U = m_U e1'_U + eta_U sig(e1_U)^lam = cF s_SI  ->  eta_SI = eta cz^lam / cF;
        # gamma1 s: [1/s]; gamma2 sig(s_U)^theta = gamma2 cF^theta sig(s)^theta [F_U]
        #   -> gamma2_SI = gamma2 cF^(theta-1); k1 sign(s) [F] -> k1 / cF;
        # 1/2 wa^T h [F/s] -> wa, wc / cF (eq. 32, 34 are linear in the weights)
        return dict(k1=g.k1 / cF, gamma1=g.gamma1, gamma2=g.gamma2 * cF ** (g.theta - 1.0),
                    eta=g.eta * cz ** g.lam / cF, k3=g.k3, beta_a=g.beta_a, beta_c=g.beta_c,
                    wa0=g.wa0 / cF, wc0=g.wc0 / cF, kappa1=g.kappa1, kappa2=g.kappa2)
    raise ValueError(controller)


def exact_dbc(c):
    """The package's DBC (eha_controller.baselines) with the cross-term coefficient c [N/m]
    on -e1 (alpha2) and -e2 (u) instead of 1. Prototype, not part of the package."""

    class Outer(DBCOuter):
        def step(self, t, z, v, F, ref, sigma1_hat_prev):
            zd, zd1, zd2, zd3 = ref_values(ref)
            z, v, F = float(z), float(v), float(F)
            check_finite('DBC position loop', t, z, v, F, float(sigma1_hat_prev),
                         zd, zd1, zd2, zd3)
            g, p = self.gains, self.params
            m, kb, k1, k2 = p.m, p.kb, g.k1, g.k2
            e1 = z - zd
            e1d = v - zd1
            x2d = zd1 - k1 * e1
            x2d_dot = zd2 - k1 * e1d
            e2 = v - x2d
            alpha2 = m * x2d_dot + kb * v - c * e1 - k2 * e2
            vdot = (-kb * v + F) / m
            e1dd = vdot - zd2
            x2d_ddot = zd3 - k1 * e1dd
            e2d = vdot - x2d_dot
            alpha2_dot = m * x2d_ddot + kb * vdot - c * e1d - k2 * e2d
            return OuterOutput(alpha2, alpha2_dot, e2, e1)

    class Inner(DBCInner):
        def step(self, t, z, v, F, outer_prev, sigma2_hat_prev):
            alpha2, alpha2_dot, e2 = (float(x) for x in outer_prev[:3])
            z, v, F = float(z), float(v), float(F)
            check_finite('DBC force loop', t, z, v, F, float(sigma2_hat_prev),
                         alpha2, alpha2_dot, e2)
            g, p = self.gains, self.params
            e3 = F - alpha2
            w = alpha2_dot - f3(v, F, p) - g.k3 * e3 - c * e2
            return InnerOutput(saturate(w / input_gain(F, w, p), g.u_max), e3, 0.0, 0.0)

    return Outer, Inner


def _job(job):
    reading, controller, traj, case, duration, Ts = job
    cz, cF, _ = READINGS[reading]
    gains = ControllerGains().replace(**si_gains(controller, cz, cF))
    name = controller
    saved = baselines.DBCOuter, baselines.DBCInner
    if controller == 'dbc-exact':
        name = 'dbc'
        baselines.DBCOuter, baselines.DBCInner = exact_dbc(cz / cF)
    try:
        scenario = get_scenario(traj, case)
        if Ts is not None:
            scenario = dataclasses.replace(scenario, Ts=Ts, substeps=max(1, round(Ts / 20e-6)))
        r = run_in_process(name, scenario, gains, duration)
        m = r.metrics()
        u = r.data.get('u')
        usat = float((abs(u) >= gains.u_max - 1e-12).mean()) if u is not None else None
    except (ValueError, FloatingPointError, OverflowError) as exc:
        m, usat = {'error': str(exc)}, None
    finally:
        baselines.DBCOuter, baselines.DBCInner = saved
    return reading, controller, traj, case, m, usat


def _cell(m):
    if 'error' in m:
        return 'error'
    f = m['full']
    return f'{f["erms"]:.4g} / {f["ea"]:.4g} / {f["emax"]:.4g}'


def format_table(out, runs):
    """Markdown: one row per reading and controller, eRMS / ea / emax (mm, 0-T) per run, and
    the largest share of control steps at the valve limit u_max over the runs."""
    rows = {}
    for rd, c, t, k, m, usat in out:
        rows.setdefault((rd, c), {})[(t, k)] = (m, usat)
    lines = ['| reading | controller | ' + ' | '.join(f'{t} {k}' for t, k in runs)
             + ' | u clamped (max) |',
             '|---|---|' + '---|' * len(runs) + '---|']
    for (rd, c), cells in rows.items():
        sat = [u for _, u in cells.values() if u is not None]
        clamped = f'{100 * max(sat):.0f} %' if sat else '-'
        lines.append(f'| ({rd}) | {c} | ' + ' | '.join(_cell(cells[r][0]) for r in runs)
                     + f' | {clamped} |')
    return '\n'.join(lines)


def main():
    ap = argparse.ArgumentParser(description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument('--duration', type=float, default=None, help='seconds (default 30)')
    ap.add_argument('--workers', type=int, default=2)
    ap.add_argument('--ts', type=float, default=None,
                    help='control period [s] (default: the canonical 1e-3; diagnostic only)')
    ap.add_argument('--runs', default=None, help='e.g. vfs:case1,ramp:case2 (default: all 4)')
    ap.add_argument('--readings', default=','.join(READINGS))
    ap.add_argument('--controllers', default=','.join(CONTROLLERS))
    ap.add_argument('--json', default=None, help='also write the results to this file')
    args = ap.parse_args()
    readings = args.readings.split(',')
    controllers = args.controllers.split(',')
    print('SI gains of each reading (Section 4.1 values read in that unit system):')
    for rd in readings:
        cz, cF, text = READINGS[rd]
        print(f'  ({rd}) {text}')
        for c in controllers:
            if c == 'dbc-exact':
                print(f'      {c}: as dbc, cross-term coefficient {cz / cF:g} N/m')
                continue
            s = ', '.join(f'{k}={v:.6g}' for k, v in si_gains(c, cz, cF).items())
            print(f'      {c}: {s}')
    runs = RUNS if args.runs is None else [tuple(r.split(':')) for r in args.runs.split(',')]
    jobs = [(rd, c, t, k, args.duration, args.ts) for rd in readings for c in controllers
            for t, k in runs]
    with Pool(args.workers) as pool:
        out = pool.map(_job, jobs)
    print()
    print(format_table(out, runs))
    if args.json:
        with open(args.json, 'w') as fh:
            json.dump([dict(reading=rd, controller=c, trajectory=t, case=k, metrics=m,
                            u_clamped=usat) for rd, c, t, k, m, usat in out], fh, indent=1)


if __name__ == '__main__':
    main()
