"""Tolerance curves (issue 19 item 4; docs/faults.md section 5): the degradation of every
controller against the severity of every fault type, each run paired with its fault-free
twin (eha_analysis.paired), and the tolerance margin (the severity at which the median
degradation passes ``MARGIN`` = 2x).

The severity grid lives here, for every module that sweeps faults (``eha tolerance``, the
detection validation): ``SEVERITIES[type]`` are factors on the magnitude of the fault's case
``CASE_OF[type]`` (registry.fault_rows: value(X) = neutral + X (value - neutral)), on a log
axis from unnoticeable to loss of tracking. ``magnitude(type, X)`` is the physical reading
(|value - neutral| in the unit of ``UNITS[type]``).

Runs: the fault at the case's onset (10 s), scored over ``POST`` s after it (the run lasts
onset + POST); one twin per controller x trajectory x seed serves every type and severity.
"""

import math
from collections.abc import Iterable, Mapping
from typing import Any

import numpy as np
import numpy.typing as npt
from eha_analysis.paired import paired_scores

from eha_bringup import gainsets, system
from eha_bringup.batch import map_runs
from eha_bringup.commands.sweep import run_seed
from eha_bringup.engine import SimResult
from eha_bringup.twin import run_case
from eha_common import registry

#: one group of runs: (controller, trajectory, seed, profile, gains file, post [s], types)
GroupJob = tuple[str, str, int, str, str, float, tuple[str, ...]]
#: a run's key: (controller, trajectory, seed, fault type, severity)
RunKey = tuple[str, str, int, str, float]
#: a run's paired scores (degradation, peak_deviation, recovery_time, recovered)
Scores = dict[str, Any]

#: the case whose fault each type's severity scales
CASE_OF = {'leakage': 'case2', 'valve_loe': 'valve_loe', 'valve_bias': 'valve_bias',
           'position_sensor': 'position_sensor', 'pressure_sensor': 'pressure_sensor'}
#: the parameter whose deviation from neutral is the physical magnitude, and its unit
PARAMETER = {'leakage': ('cf0', 'Cf0 [m^3/(s Pa^0.5)]'), 'valve_loe': ('rho', '1 - rho'),
             'valve_bias': ('bias', 'bias [V]'),
             'position_sensor': ('bias', 'position bias [m]'),
             'pressure_sensor': ('bias', 'load-pressure bias [Pa]')}


def _case_value(ftype: str) -> tuple[float, float]:
    name, _unit = PARAMETER[ftype]
    params = dict(registry.CASES[CASE_OF[ftype]].fault_parameters)
    neutral = dict(registry.fault_type(ftype).magnitude)[name]
    return params[name], neutral


def magnitude(ftype: str, severity: float) -> float:
    """The physical magnitude |value(X) - neutral| of ``ftype`` at severity X."""
    value, neutral = _case_value(ftype)
    return abs(severity * (value - neutral))


def severity_of(ftype: str, mag: float) -> float:
    """The severity X at which ``ftype``'s physical magnitude is ``mag``."""
    value, neutral = _case_value(ftype)
    return float(mag) / abs(value - neutral)


def _grid(ftype: str, lo: float, hi: float, n: int) -> tuple[float, ...]:
    return tuple(float(severity_of(ftype, m)) for m in np.geomspace(lo, hi, n))


#: physical grids (log axis): Cf0 1e-11..2e-7 m^3/(s Pa^0.5); 1 - rho 1e-3..0.99; valve
#: bias 0.1 mV..5 V (0.001-50 % of u_max); position bias 0.01 um..10 mm; pressure bias
#: 100 Pa..10 MPa (0.0006-62 % of Ps)
SEVERITIES = {
    'leakage': _grid('leakage', 1e-11, 2e-7, 14),
    'valve_loe': _grid('valve_loe', 1e-3, 0.99, 12),
    'valve_bias': _grid('valve_bias', 1e-4, 5.0, 12),
    'position_sensor': _grid('position_sensor', 1e-8, 1e-2, 13),
    'pressure_sensor': _grid('pressure_sensor', 1e2, 1e7, 12),
}
UNITS = {k: v[1] for k, v in PARAMETER.items()}
#: the paper's printed Cf0 under its two unit readings (marked on the leakage curve)
PAPER_CF0 = {'3.5e-8 read in SI': 3.5e-8, '3.5e-8 with P_L in MPa = 3.5e-11': 3.5e-11}
MARGIN = 2.0        # the degradation that defines the tolerance margin
POST = 6.0          # s scored after the onset (default; the run lasts onset + POST)
ONSET = 10.0        # s: every case's onset (registry.CASES)


def margin(severities: npt.ArrayLike, degradation: npt.ArrayLike,
           level: float = MARGIN) -> float | None:
    """The severity at which ``degradation`` (median per severity, ascending severities)
    first passes ``level``: log-linear interpolation between the last point below and the
    first at or above; the first severity if it is already there; None if never."""
    x = np.asarray(severities, float)
    y = np.asarray(degradation, float)
    if x.shape != y.shape or x.ndim != 1 or x.size == 0:
        raise ValueError('margin: severities and degradation must be 1-D of one length')
    if np.any(np.diff(x) <= 0) or np.any(x <= 0):
        raise ValueError('margin: severities must be positive and ascending')
    above = np.nonzero(y >= level)[0]       # NaN never counts as passing
    if above.size == 0:
        return None
    i = int(above[0])
    if i == 0:
        return float(x[0])
    y0, y1 = y[i - 1], y[i]
    if not math.isfinite(y1):
        return float(x[i])
    f = (level - y0) / (y1 - y0)
    return float(np.exp(np.log(x[i - 1]) + f * (np.log(x[i]) - np.log(x[i - 1]))))


def _score(result: SimResult, twin: SimResult, t0: float) -> Scores:
    return paired_scores(result.t, result.e, twin.e, t0)


def _diverged() -> Scores:
    return {'degradation': math.inf, 'peak_deviation': math.inf, 'recovery_time': None,
            'recovered': False}


def run_group(job: GroupJob) -> list[tuple[RunKey, Scores]]:
    """Every type x severity of one controller x trajectory x seed against one twin ->
    [((controller, trajectory, seed, type, severity), scores)]."""
    controller, trajectory, seed, profile, gains_file, post, types = job
    sections = (system.profile_sections(profile, seed, random_mismatch=True),) \
        if profile != 'ideal' else ()
    gains = gainsets.load(gains_file, controller)
    duration = ONSET + post
    out: list[tuple[RunKey, Scores]] = []
    with np.errstate(all='ignore'):
        twin = run_case(controller, trajectory, 'case1', 1.0, gains, duration, sections)
        for ftype in types:
            case = CASE_OF[ftype]
            onset = registry.CASES[case].t0
            assert onset is not None    # CASE_OF names cases with a fault
            t0 = float(onset)
            for x in SEVERITIES[ftype]:
                try:
                    r = run_case(controller, trajectory, case, x, gains, duration, sections)
                    s = _score(r, twin, t0)
                    s = {k: s[k] for k in ('degradation', 'peak_deviation', 'recovery_time',
                                           'recovered')}
                except (FloatingPointError, ValueError):
                    s = _diverged()
                out.append(((controller, trajectory, seed, ftype, x), s))
    return out


def seeds_of(profile: str, n: int, seed: int = 0) -> list[int]:
    """The run seeds (eha sweep's run_seed); ideal has no randomness: one run."""
    return [0] if profile == 'ideal' else [run_seed(seed, i) for i in range(n)]


def sweep(controllers: Iterable[str], trajectories: Iterable[str], types: Iterable[str],
          profile: str = 'ideal', seeds: int = 20, seed: int = 0, gains_file: str = 'tuned',
          post: float = POST, workers: int = 2) -> dict[RunKey, Scores]:
    """{(controller, trajectory, seed, type, severity): scores} over the grid."""
    jobs = [(c, tr, s, profile, gains_file, post, tuple(types)) for c in controllers
            for tr in trajectories for s in seeds_of(profile, seeds, seed)]
    groups = map_runs(run_group, jobs, workers)
    return {k: v for g in groups for k, v in g}


def curves(results: Mapping[RunKey, Scores]) -> dict[tuple[str, str, str], dict[str, Any]]:
    """{(type, controller, trajectory): {severity, magnitude, median, p5, p95, recovered,
    margin, margin_magnitude}} from ``sweep``'s results."""
    groups: dict[tuple[str, str, str], dict[float, list[Scores]]] = {}
    for (c, tr, _s, ftype, x), sc in results.items():
        groups.setdefault((ftype, c, tr), {}).setdefault(x, []).append(sc)
    out: dict[tuple[str, str, str], dict[str, Any]] = {}
    for key, by_x in groups.items():
        xs = sorted(by_x)
        deg = [np.array([s['degradation'] for s in by_x[x]], float) for x in xs]
        med = [float(np.median(d)) for d in deg]
        m = margin(xs, med)
        out[key] = {'severity': xs, 'magnitude': [magnitude(key[0], x) for x in xs],
                    'median': med,
                    'p5': [float(np.percentile(d, 5)) for d in deg],
                    'p95': [float(np.percentile(d, 95)) for d in deg],
                    'recovered': [float(np.mean([s['recovered'] for s in by_x[x]]))
                                  for x in xs],
                    'runs': len(by_x[xs[0]]), 'margin': m,
                    'margin_magnitude': None if m is None else magnitude(key[0], m)}
    return out
