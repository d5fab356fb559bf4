"""Fault-monitor thresholds from fault-free calibration runs, and their validation on
held-out runs (``eha detect``; docs/faults.md section 3).

**Trip level.** A check (eha_observers.monitor.CHECKS) trips when its residual stays beyond
its threshold for ``persist`` consecutive steps after ``monitor.t_start``. So a run raises
that check's alarm exactly when the threshold is below the run's *trip level*
``L = max_k min_{j = k-persist+1 .. k} res_j`` (over steps from t_start on, the flow and
force checks from learn_time on; the position check's step test: ``max |r_k|``). One
fault-free run gives one trip level per statistic (``STATS``), whatever the threshold.

**Calibration.** Per profile, fault-free runs (case1, every built-in controller x
``CAL_TRAJECTORIES``, seeds ``calibration_seeds``; the realistic profile draws its model
mismatch and valve gain per seed, system.profile_sections(random_mismatch=True)); each
threshold = ``margin`` x the ``quantile`` of the trip levels (numpy's linear quantile), at
least its floor (``floors``: what a healthy system may show that calibration runs do not
contain: a valve's null offset, an abrupt actuator fault's kinematic transient).
Written to config/monitor.yaml under the profile's name with the seeds, quantile and margin;
system.profile_sections applies it (the ``fault_monitor`` section of every profile).
Reproducible: :func:`calibrate` from the same seeds gives the same numbers (a test).

**Validation.** On held-out seeds (disjoint from the calibration seeds, both named in the
output): the false-alarm rate of fault-free runs, and per fault type and severity detection
probability, isolation accuracy and delay (median, p95), and each fault's degradation
against its fault-free twin (the same seed, severity 0): eRMS after the onset over the twin's
eRMS over the same window. A threshold-quantile table (ROC-style) repeats false alarms and
detection for other quantiles, from the same runs (alarm_step over the recorded residuals).
"""

import math
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
import numpy.typing as npt
from eha_common.registry import CASES, FAULT_TYPES, fault_rows
from eha_observers.monitor import alarms_over, run_monitor, thresholds
from eha_observers.monitor_alarm import CHECKS
from eha_observers.monitor_rows import (
    CALIBRATED_ROWS,
    MONITOR_ROWS,
    calibrated_rows,
    controller_row,
)

from eha_bringup import gainsets, jit_engine, system, tolerance
from eha_bringup.batch import map_runs
from eha_bringup.engine import prepare
from eha_bringup.scenarios import get_scenario
from eha_common import blocks

FloatArray = npt.NDArray[np.float64]
#: {statistic (STATS): trip level} of one run
Levels = dict[str, float]
#: {monitor row: threshold}
Rows = dict[str, float]
#: the calibration's trip-level table: one row per run (controller, trajectory, seed, gains,
#: the levels), monitor_levels_<profile>.csv
Table = list[dict[str, Any]]
#: one run of a calibration or validation: controller, trajectory, case, severity, profile,
#: seed, duration, plant rows, threshold sets {label: rows}, gain set name
Job = tuple[str, str, str, float, str, int, float | None, dict[str, Any] | None,
            dict[str, Rows] | None, str | None]

#: the calibrated statistics: (name, threshold row, column of check_values or 'spike')
STATS = (('leakage', 'monitor.cf_threshold', 0),
         ('valve_loe', 'monitor.rho_threshold', 1),
         ('valve_bias', 'monitor.bias_threshold', 2),
         ('position_sensor', 'monitor.kin_threshold', 3),
         ('position_step', 'monitor.kin_spike', 'spike'),
         ('pressure_sensor', 'monitor.sigma1_threshold', 4))
#: the gain sets of the calibration per profile (None: each controller's defaults; in
#: realistic draws the default gains lose tracking, issue 19: the tuned set only)
CAL_GAINS = {'ideal': (None, 'tuned'), 'realistic': ('tuned',), 'bench': ('tuned_bench',)}
#: the controllers of the calibration: the paper's three (the practitioner's baselines
#: pidff and adrc came later; with them in, ADRC's realistic oscillations would set the
#: thresholds and blind the monitor: docs/faults.md)
CAL_CONTROLLERS = ('dbc', 'bsmcdo', 'proposed')
#: calibration trajectories per profile. realistic, bench: all four, on the calibration
#: seeds (the validation's seeds are held out): with the tuning trajectories vfs and ramp
#: alone, DBC's force residual on scurve and multisine (holds and fast moves: up to 16.8 N
#: against 12.6 N on vfs and ramp) crossed the thresholds in 4 of 200 held-out realistic
#: runs, at every quantile (docs/faults.md section 3). ideal (deterministic: the seed
#: changes nothing, so a held-out seed is the same run) keeps multisine and scurve out:
#: they are its only held-out data
__all__ = ("CHECKS",)
CAL_TRAJECTORIES = {'ideal': ('vfs', 'ramp'),
                    'realistic': ('vfs', 'ramp', 'multisine', 'scurve'),
                    'bench': ('vfs', 'ramp', 'multisine', 'scurve')}
QUANTILE = 0.995
MARGIN = 1.25
#: the quantiles of the ROC-style table
ROC_QUANTILES = (0.9, 0.95, 0.99, 0.995, 1.0)
#: a run whose true tracking error has an RMS above this [m] lost tracking (10 x the
#: motionless piston's vfs error): not calibration data, counted apart
DIVERGED = 0.1
#: the valve-bias threshold's floor [fraction of u_max]: a healthy servo valve's null
#: offset (a few % of rated current) is not a fault; the monitor's flow baseline learns it,
#: so the threshold is on a *change* of the offset, and the floor only keeps it above the
#: resolution of the valve's input (a bench DAC step of 4.9 mV: 0.05 % of u_max)
BIAS_FLOOR = 0.0005
#: floors of the kinematic thresholds [m/s]: an abrupt actuator or pressure-sensor fault
#: changes the acceleration within a sample, which the trapezoidal residual shows for one
#: or two samples (up to ~1e-3 m/s for a step valve LOE of rho = 0.5); a position fault
#: below these (a bias step < 10 um, a drift < 0.5 mm/s) is below what matters here
KIN_FLOORS = {'monitor.kin_threshold': 5e-4, 'monitor.kin_spike': 1e-2}
#: the step test's floor [m/s] where the velocity is differenced from the encoder
#: (realism.v_from_z: realistic, bench): the monitor runs the same filter over the z it
#: receives, so its residual is exactly 0 while the encoder is healthy (every calibration
#: run's trip level is 0) and no actuator fault moves it; the floor is half an encoder
#: count (1 um) per sample (1 ms): a bias step of 0.5 um or more trips it. With 1e-2 the
#: 3-10 um biases that degrade tracking by 1.2-1.8x went undetected (docs/faults.md)
KIN_SPIKE_FLOOR_ENCODER = 5e-4
#: floors of the flow thresholds: 10x or more below the smallest leak (Cf0 ~3e-9) and
#: valve LOE (1 - rho ~0.05) that degrade a controller's tracking by 1.2x on the realistic
#: tolerance curves (docs/tolerance-realistic), so that a deterministic profile's
#: noise-free calibration (ideal: the few distinct runs of vfs and ramp) does not set a
#: threshold that a held-out trajectory's healthy transient crosses
FLOW_FLOORS = {'monitor.cf_threshold': 1e-10, 'monitor.rho_threshold': 0.005}
#: calibration seeds 0 .. n-1, held-out seeds HELD_OUT_BASE + i (disjoint)
CAL_RUNS = {'ideal': 1, 'realistic': 12, 'bench': 12}
HELD_OUT_BASE = 100000
#: the fault cases validated: (label, tolerance type (eha_bringup.tolerance: its case and
#: its severity grid SEVERITIES), extra plant rows, severities or None: the type's grid)
FaultCase = tuple[str, str, dict[str, Any], tuple[float, ...] | None]
FAULT_CASES: tuple[FaultCase, ...] = (
               ('leakage', 'leakage', {}, None),
               ('valve_loe', 'valve_loe', {}, None),
               ('valve_bias', 'valve_bias', {}, None),
               ('position_sensor bias', 'position_sensor', {}, None),
               ('position_sensor stuck', 'position_sensor',
                {'faults.position_sensor.mode': 'stuck'}, (1.0,)),
               ('pressure_sensor bias', 'pressure_sensor', {}, None))


def trip_levels(t: FloatArray, res: FloatArray, kin_raw: FloatArray,
                values: Mapping[str, Any]) -> Levels:
    """{stat: trip level} of one run (see the module docstring) from the monitor's recorded
    residuals (monitor.run_monitor: ``residuals``, ``kin_raw``) and its parameter values."""
    on = t >= values['monitor.t_start']
    learnt = on & (t >= values['monitor.learn_time'])
    out: Levels = {}
    for name, _row, col in STATS:
        if not isinstance(col, int):        # 'spike': the step test
            x = np.abs(kin_raw[on])
            out[name] = float(x.max()) if x.size else -math.inf
            continue
        x = res[on if col == 3 else learnt, col]
        p = int(values['monitor.kin_persist' if col == 3 else 'monitor.persist'])
        if x.size < p:
            out[name] = -math.inf
            continue
        win = np.lib.stride_tricks.sliding_window_view(x, p)
        out[name] = float(win.min(axis=1).max())
    return out


def thresholds_from(levels: Sequence[Mapping[str, float]], quantile: float = QUANTILE,
                    margin: float = MARGIN) -> Rows:
    """{threshold row: value}: margin x the quantile of each statistic's trip levels
    (``levels``: a list of trip_levels dicts). A statistic whose quantile is not positive
    (a residual that never leaves 0) keeps margin x its largest magnitude, floored at the
    smallest positive double so that the check still means 'beyond the calibration'."""
    out = {}
    for name, row, _col in STATS:
        x = np.array([lv[name] for lv in levels], dtype=float)
        q = float(np.quantile(x, quantile))
        value = margin * q if q > 0 else max(margin * float(np.abs(x).max()), 5e-324)
        out[row] = float(f'{value:.3g}') if value > 0 else value
    return out


def run_case(controller: str, trajectory: str, case: str, severity: float, profile: str,
             seed: int, duration: float | None = None, plant: Mapping[str, Any] | None = None,
             monitor_rows: Mapping[str, Any] | None = None,
             gains: Any = None) -> tuple[dict[str, FloatArray], dict[str, Any], float | None]:
    """One run with the monitor: (data, monitor values, onset or None). ``monitor_rows``
    override the profile's thresholds (a pooled threshold row the running controller's
    calibrated one too)."""
    sc = get_scenario(trajectory, case, severity)
    rows = dict(plant or {})
    if severity == 0.0:
        rows = {}
    sections = [system.profile_sections(profile, seed, random_mismatch=profile != 'ideal')]
    if rows:
        sections.append({'plant': rows})
    if monitor_rows:      # a pooled row overrides the controller's calibrated one too
        sections.append({'fault_monitor': {**dict(monitor_rows), **{
            controller_row(controller, k): v for k, v in monitor_rows.items()
            if k in CALIBRATED_ROWS}}})
    with np.errstate(all='ignore'):
        res = jit_engine.run(controller, sc, gains, duration, sections=tuple(sections),
                             monitor=True)
    _n, _ts, values = prepare(controller, sc, gains, duration, sections=tuple(sections))
    data = res.data
    if 'residuals' not in data:            # the Python engine: the monitor over its arrays
        data.update(run_monitor(values['fault_monitor'], sc.Ts, data['t'], data['z'],
                                data['v'], data['F'], data['sigma1_hat'],
                                data['sigma2_hat'], data['u']))
    onset = sc.t_fault if CASES[case].fault is not None and severity > 0 else None
    return data, values['fault_monitor'], onset


def _job(job: Job) -> dict[str, Any]:
    """One run of a calibration or a validation: its trip levels, its first alarm under each
    threshold set of ``sets`` ({label: rows}), the post-onset eRMS (true position)."""
    (controller, trajectory, case, severity, profile, seed, duration, plant, sets,
     gains_name) = job
    gains = gainsets.load(gains_name, controller) if gains_name else None
    try:
        data, values, onset = run_case(controller, trajectory, case, severity, profile, seed,
                                       duration, plant, gains=gains)
    except (FloatingPointError, ValueError) as exc:
        return {'job': job[:6], 'diverged': str(exc)}
    t = data['t']
    e = data['z_true'] - data['z_d']
    if not np.all(np.isfinite(e)) or (onset is None
                                      and float(np.sqrt(np.mean(e ** 2))) > DIVERGED):
        return {'job': job[:6], 'diverged': f'eRMS above {DIVERGED} m (lost tracking)'}
    out: dict[str, Any] = {'job': job[:6], 'gains': gains_name, 'onset': onset,
                           'levels': trip_levels(t, data['residuals'], data['kin_raw'],
                                                 values)}
    t_from = onset if onset is not None else 10.0
    m = t >= t_from
    out['erms_after'] = float(np.sqrt(np.mean(e[m] ** 2))) if m.any() else math.nan
    alarms: dict[str, tuple[int | None, float | None]] = {}
    for label, rows in (sets or {}).items():
        alarms[label] = alarms_over(t, data['residuals'], data['kin_raw'],
                                    thresholds({**values, **rows}))
    out['alarms'] = alarms
    return out


def run_jobs(jobs: Sequence[Job], workers: int = 2) -> list[dict[str, Any]]:
    return map_runs(_job, jobs, workers, chunksize=4)


def calibration_seeds(profile: str, runs: int | None = None) -> list[int]:
    return list(range(runs if runs is not None else CAL_RUNS[profile]))


def held_out_seeds(runs: int) -> list[int]:
    return [HELD_OUT_BASE + i for i in range(runs)]


def calibrate(profile: str, runs: int | None = None, quantile: float = QUANTILE,
              margin: float = MARGIN, controllers: Sequence[str] | None = None,
              trajectories: Sequence[str] | None = None, duration: float | None = None,
              workers: int = 2, gains: Sequence[str | None] | None = None,
              ) -> tuple[Rows, dict[str, Any], Table]:
    """(thresholds {row: value}, record for config/monitor.yaml, the trip levels).
    ``gains``: the gain sets (None: the defaults) every controller runs with;
    ``trajectories``: default CAL_TRAJECTORIES[profile]."""
    seeds = calibration_seeds(profile, runs)
    trajectories = tuple(trajectories or CAL_TRAJECTORIES[profile])
    gains = gains or CAL_GAINS.get(profile, (None,))
    controllers = list(controllers or CAL_CONTROLLERS)
    jobs = [(c, tr, 'case1', 1.0, profile, s, duration, None, None, g)
            for s in seeds for c in controllers for tr in trajectories for g in gains]
    results = run_jobs(jobs, workers)
    bad = [r for r in results if 'diverged' in r]
    results = [r for r in results if 'diverged' not in r]
    if not results:
        raise RuntimeError(f'every calibration run lost tracking, e.g. {bad[0]["job"]}')
    table: Table = [{'controller': r['job'][0], 'trajectory': r['job'][1],
                     'seed': r['job'][5], 'gains': r['gains'] or 'default', **r['levels']}
                    for r in results]
    record: dict[str, Any] = {
        'quantile': float(quantile), 'margin': float(margin),
        'calibration_seeds': [int(seeds[0]), int(seeds[-1])],
        'controllers': controllers, 'trajectories': list(trajectories),
        'case': 'case1', 'gains': [g or 'default' for g in gains],
        'duration': float(duration) if duration else 30.0,
        'lost_tracking': [list(r['job']) for r in bad]}
    record = record_from_table(profile, table, record)
    return dict(record['thresholds']), record, table


def record_from_table(profile: str, table: Table,
                      record: Mapping[str, Any]) -> dict[str, Any]:
    """``record`` (the calibration's seeds, controllers, trajectories, gains...) with what
    the trip-level table ``table`` (one row per run, monitor_levels_<profile>.csv) gives:
    the pooled and per-controller thresholds at the record's quantile and margin, the
    floors, the largest trip levels, the ROC-style sets (eha detect --calibrate
    --from-levels recomputes these without a run)."""
    levels = levels_from_table(table)
    q, m = record['quantile'], record['margin']
    return {**record, 'runs': len(table), 'floors': floors(profile),
            'thresholds': apply_floors(thresholds_from(levels, q, m), profile),
            'by_controller': thresholds_by_controller(table, q, m, profile),
            'trip_level_max': {n: float(max(lv[n] for lv in levels)) for n, _r, _c in STATS},
            'roc': roc_sets(table, profile)}


def thresholds_by_controller(table: Table, quantile: float = QUANTILE, margin: float = MARGIN,
                             profile: str | None = None) -> dict[str, Rows]:
    """{controller: {threshold row: value}}: each controller's own thresholds from its rows
    of the calibration's trip-level table (the monitor applies its controller's: DBC's
    force residual is 5-10x the proposed controller's, so one pooled threshold blinds the
    monitor of the quieter controllers)."""
    ctls = sorted({row['controller'] for row in table})
    return {c: apply_floors(thresholds_from(levels_from_table(
        [row for row in table if row['controller'] == c]), quantile, margin), profile)
        for c in ctls}


def levels_from_table(table: Table) -> list[Levels]:
    return [{name: float(row[name]) for name, _r, _c in STATS} for row in table]


def encoder_velocity(profile: str) -> bool:
    """Whether ``profile`` differences its velocity from the encoder (the monitor's
    monitor.v_cutoff > 0: realism.v_from_z)."""
    mon = system.profile_sections(profile, 0).get('fault_monitor', {})
    return float(mon.get('monitor.v_cutoff', 0.0)) > 0.0


def floors(profile: str | None = None) -> Rows:
    """{threshold row: floor} (BIAS_FLOOR, KIN_FLOORS, FLOW_FLOORS; the step test's
    KIN_SPIKE_FLOOR_ENCODER in a profile whose velocity comes from the encoder). The bias
    floor only where the valve input has a resolution (bench: its DAC) or the calibration
    few distinct runs (ideal, deterministic); realistic has neither (a continuous input,
    a random draw per seed), and its calibrated bias thresholds (1.1-2.4 mV) see the
    5.1 mV bias that degrades DBC's tracking by 1.3x (the 5 mV floor did not)."""
    kin = dict(KIN_FLOORS)
    if profile is not None and encoder_velocity(profile):
        kin['monitor.kin_spike'] = KIN_SPIKE_FLOOR_ENCODER
    bias = {'monitor.bias_threshold': bias_floor()} if (
        profile is None or profile == 'ideal' or dac_step(profile) > 0.0) else {}
    return {**bias, **kin, **FLOW_FLOORS}


def dac_step(profile: str) -> float:
    """The valve input's resolution [V] in ``profile`` (realism.dac_quantum; 0: none)."""
    return float(system.profile_sections(profile, 0).get('plant', {}).get(
        'realism.dac_quantum', 0.0))


def apply_floors(thr: Mapping[str, float], profile: str | None = None) -> Rows:
    """The thresholds raised to their floors (``floors(profile)``) and held inside their
    rows' ranges (a level beyond a row's maximum, e.g. 1 - rho_hat above 1 in bench, is
    that maximum: the check cannot trip in that profile; the nodes refuse values out of
    range)."""
    top = {r.name: r.max for r in MONITOR_ROWS if r.max is not None}
    low = floors(profile)
    return {row: min(max(v, low.get(row, v)), top.get(row, math.inf))
            for row, v in thr.items()}


def bias_floor() -> float:
    """BIAS_FLOOR x the valve's range [V] (eha_common.blocks: the plant's valve.u_max)."""
    spec = next(s for s in blocks.PLANT.param_specs() if s.name == 'valve.u_max')
    return BIAS_FLOOR * float(spec.default)


def severity_grid(ftype: str, severities: Sequence[float] | None = None) -> list[float]:
    """The severities of ``severities`` (default: the tolerance grid of ``ftype``,
    eha_bringup.tolerance.SEVERITIES) that registry.fault_rows accepts for its case."""
    out = []
    for s in severities or tolerance.SEVERITIES[ftype]:
        try:
            fault_rows(tolerance.CASE_OF[ftype], s)
        except ValueError:
            continue
        out.append(s)
    return out


def roc_sets(table: Table, profile: str | None = None) -> dict[str, Rows]:
    """{label: monitor rows} of the ROC-style table: each quantile of ROC_QUANTILES at the
    margin, pooled and per controller, from the calibration's trip-level table (the floors
    of ``profile`` kept; monitor.calibrated_rows)."""
    out = {}
    for q in ROC_QUANTILES:
        pooled = apply_floors(thresholds_from(levels_from_table(table), q, MARGIN), profile)
        out[f'q={q:g}'] = calibrated_rows(pooled, thresholds_by_controller(
            table, q, MARGIN, profile))
    return out


def check_of(label: str) -> str:
    """The monitor check that must name a validated fault (its FaultType)."""
    return FAULT_TYPES[label.split()[0]].name


def case_of(ftype: str) -> str:
    """The case whose fault a tolerance type's severity scales."""
    return tolerance.CASE_OF[ftype]
