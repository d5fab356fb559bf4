"""The fault monitor's parameter rows (eha_observers.monitor, docs/faults.md section 3):
its settings and thresholds, and the thresholds calibrated per controller
(``monitor.<controller>.<threshold>``) with the helpers that name and fill them. No numba
here: system.profile_sections reads these without loading the numerical core.
"""

from collections.abc import Mapping

from eha_common.params import ParamSpec
from eha_common.registry import BUILTIN_CONTROLLERS, DEFAULT_CONTROLLER

#: the monitor's rows (defaults: the thresholds of docs/faults.md)
MONITOR_ROWS = (
    ParamSpec('monitor.window', 1.0, 'Time constant [s] of the weighted least-squares fit.',
              min=1e-3, max=1e3),
    ParamSpec('monitor.t_start', 1.0, 'No alarm before this sim time [s] (start transient).',
              min=0.0, max=1e6),
    ParamSpec('monitor.learn_time', 3.0, 'The flow and force-balance checks start at this '
              'sim time [s] (their healthy baselines learn first; the kinematic check starts '
              'at monitor.t_start).', min=0.0, max=1e6),
    ParamSpec('monitor.persist', 50, 'Steps a flow or force residual must stay beyond its '
              'threshold.',
              min=1, max=100000),
    ParamSpec('monitor.cf_threshold', 1.5e-10, 'Leakage alarm: cf_hat above this '
              '[m^3/(s Pa^0.5)].', min=0.0, max=1.0),
    ParamSpec('monitor.rho_threshold', 0.05, 'Valve LOE alarm: 1 - rho_hat above this.',
              min=0.0, max=1.0),
    ParamSpec('monitor.bias_threshold', 1e-3, 'Valve bias alarm: |bias_hat| above this [V].',
              min=0.0, max=100.0),
    ParamSpec('monitor.kin_threshold', 5e-4, 'Position sensor alarm: |dz/dt - v| above this '
              '[m/s].', min=0.0, max=100.0),
    ParamSpec('monitor.kin_spike', 1e-2, 'Position sensor alarm at once: |dz/dt - v| above '
              'this in one step [m/s] (a bias step shows in one sample only).',
              min=0.0, max=1e3),
    ParamSpec('monitor.kin_tau', 0.02, 'Time constant [s] of the kinematic residual\'s '
              'low-pass.', min=1e-4, max=10.0),
    ParamSpec('monitor.kin_persist', 10, 'Steps |dz/dt - v| must stay above '
              'monitor.kin_threshold (an abrupt valve fault gives two steps above it).',
              min=1, max=100000),
    ParamSpec('monitor.sigma1_threshold', 30.0, 'Pressure sensor alarm: |sigma1_hat - its '
              'healthy baseline| above this [N].', min=0.0, max=1e9),
    ParamSpec('monitor.isolate_window', 2.0, 'Time [s] from the first flow check that trips '
              '(leakage, valve LOE, valve bias) to the alarm, which names the flow hypothesis '
              'with the largest explained sum of squares then.', min=0.0, max=100.0),
    ParamSpec('monitor.cmd_ratio', 1.25, 'Where the flow decision would name valve bias, it '
              'names valve LOE when the commanded-flow LOE hypothesis (regressor -Q_nom(u), '
              'eq. 2: a saturated valve that hardly moves the piston) has its 1 - rho beyond '
              'monitor.rho_threshold and explains this many times the bias hypothesis\' sum '
              'of squares (0: off).',
              min=0.0, max=100.0),
    ParamSpec('monitor.reset', False, 'Toggle to clear a latched alarm.'),
    ParamSpec('monitor.baseline_window', 20.0, 'Time constant [s] of the healthy baselines '
              '(flow, force balance) the residuals are taken against; they stop learning '
              'while a flow check is pending or an alarm is latched.', min=1e-2, max=1e4),
    ParamSpec('monitor.flow_tau', 0.02, 'Time constant [s] of the low-pass on P_L and v in '
              'the flow regressors (the matched DO\'s estimate lags; 0: none).',
              min=0.0, max=10.0),
    ParamSpec('monitor.v_cutoff', 0.0, 'Cut-off [Hz] of the low-pass the measured velocity '
              'is differenced from the encoder with (the profile\'s realism.v_cutoff when '
              'realism.v_from_z); 0: a velocity sensor (trapezoidal kinematic residual).',
              min=0.0, max=1e5),
    ParamSpec('controller', DEFAULT_CONTROLLER, 'The controller that runs (every node\'s '
              'controller row): the monitor applies the thresholds calibrated for it '
              '(monitor.<controller>.<threshold>) where they are set.', read_only=True),
)
#: the thresholds a calibration sets (eha_bringup.detection.STATS), each also per controller
CALIBRATED_ROWS = ('monitor.cf_threshold', 'monitor.rho_threshold', 'monitor.bias_threshold',
                   'monitor.kin_threshold', 'monitor.kin_spike', 'monitor.sigma1_threshold')


def controller_row(controller: str, row: str) -> str:
    """The row of threshold ``row`` calibrated for ``controller``: monitor.<controller>.<x>."""
    return f'monitor.{controller}.{row.split(".", 1)[1]}'


def calibrated_rows(pooled: Mapping[str, float],
                    by_controller: Mapping[str, Mapping[str, float]]) -> dict[str, float]:
    """The monitor rows of a calibration (config/monitor.yaml): the pooled thresholds
    ``pooled`` {row: value} and each controller's {controller: {row: value}} as its
    monitor.<controller>.<threshold> rows."""
    out = {k: float(v) for k, v in pooled.items()}
    for c, thr in by_controller.items():
        out.update({controller_row(c, k): float(v) for k, v in thr.items()})
    return out


#: per built-in controller, the calibrated thresholds (-1: not calibrated for it, the pooled
#: row applies); ranges those of the pooled rows
CONTROLLER_ROWS = tuple(
    ParamSpec(controller_row(c.name, spec.name), -1.0, f'{spec.description} Calibrated for '
              f'{c.name} (-1: {spec.name} applies).', min=-1.0, max=spec.max)
    for c in BUILTIN_CONTROLLERS for spec in MONITOR_ROWS if spec.name in CALIBRATED_ROWS)
