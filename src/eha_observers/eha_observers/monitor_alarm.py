"""The fault monitor's decision rule (docs/faults.md section 3): from the checks' residuals
of one step (eha_observers.monitor_residuals.check_values) to the latched alarm, its code
and the isolated type.

A sensor check (position, pressure) raises the alarm when its residual stays beyond its
threshold for ``monitor.persist`` steps (the kinematic one: ``monitor.kin_persist`` steps of
its low-pass, or one step of the raw residual beyond ``monitor.kin_spike``). A flow check
(leakage, valve LOE, valve bias: nearly collinear in closed loop, so any of them may trip
first) makes its bit pending and freezes the baselines; ``monitor.isolate_window`` later the
alarm names the flow hypothesis with the largest explained sum of squares among those whose
estimate is still beyond its own threshold (the confirmation; none: the pending state is
dropped), or valve LOE where valve bias won but the commanded-flow LOE hypothesis explains
``monitor.cmd_ratio`` times more (a saturated valve that hardly moves the piston).
``@jitable``: the node, the Python engine and the jitted engine run this one implementation
(eha_observers.monitor).
"""

import numpy as np
import numpy.typing as npt
from eha_common.registry import FAULT_TYPES

from eha_observers.monitor_residuals import inlined

#: the residual checks in order (their bits: FaultType.code, 1 << index)
CHECKS = ('leakage', 'valve_loe', 'valve_bias', 'position_sensor', 'pressure_sensor')
assert all(FAULT_TYPES[n].code == 1 << i for i, n in enumerate(CHECKS))
#: the thresholds' rows in the order of the array alarm_step reads
THRESHOLD_ROWS = ('monitor.t_start', 'monitor.persist', 'monitor.cf_threshold',
                  'monitor.rho_threshold', 'monitor.bias_threshold', 'monitor.kin_threshold',
                  'monitor.kin_spike', 'monitor.kin_persist', 'monitor.sigma1_threshold',
                  'monitor.isolate_window', 'monitor.learn_time', 'monitor.cmd_ratio')
#: the alarm state (alarm_step): latched code, isolated check (-1: none), alarm time
#: and the flow checks' pending bits and the time they became pending (-1: none)
AL_CODE, AL_FIRST, AL_T, AL_PEND, AL_PEND_T = range(5)
AL_SIZE = 5

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.int64]


@inlined
def alarm_state() -> FloatArray:
    """A cleared alarm state (alarm_step)."""
    al = np.zeros(AL_SIZE)
    al[AL_FIRST] = -1.0
    al[AL_PEND_T] = -1.0
    return al


@inlined
def frozen(al: FloatArray) -> bool:
    """Whether the baselines stop learning: a flow check pending or an alarm latched."""
    return bool(al[AL_PEND_T] >= 0.0 or al[AL_CODE] != 0.0)


@inlined
def alarm_step(cnt: IntArray, al: FloatArray, t: float, res: FloatArray, kin_raw: float,
               thr: FloatArray) -> None:
    """The alarm logic of one step, in place: ``cnt`` (int, one per check) counts the steps a
    residual ``res`` (check_values) has stayed beyond its threshold (``thr``: the values of
    THRESHOLD_ROWS; t [s], kin_raw [m/s]), ``al`` (AL_*, alarm_state) the latched code, the
    isolated check and its time. A sensor check (position, pressure) raises the alarm when it
    trips. A flow check (leakage, valve LOE, valve bias: collinear in closed loop, so any of
    them may trip first) makes its bit pending; ``monitor.isolate_window`` after the first
    pending bit the alarm is raised with the bit of the flow hypothesis with the largest
    explained sum of squares (res[5:8]) at that step among those still beyond their
    thresholds, or valve LOE where valve bias won but the commanded-flow hypothesis (res[8]:
    its 1 - rho beyond the LOE threshold) explains monitor.cmd_ratio times more (res[9]); a
    sensor check that tripped meanwhile is the isolated type; the other flow checks, still
    beyond, follow."""
    if t < thr[0]:
        return
    for i in range(5):
        thr_i = thr[2 + i] if i < 4 else thr[8]
        if i != 3 and t < thr[10]:
            continue
        need = thr[1]
        beyond = res[i] > thr_i
        if i == 3:
            need = thr[7]
            if abs(kin_raw) > thr[6]:   # the step test: one sample of r beyond kin_spike
                beyond = True
                need = 1.0
        if beyond:
            cnt[i] += 1
        else:
            cnt[i] = 0
        bit = 1 << i
        code = int(al[AL_CODE])
        if i == 4 and 0.0 <= al[AL_PEND_T] < t:
            # a flow check pending since an earlier step: the force residual's excursion
            # is the flow fault's transient (a valve fault trips the flow checks first, a
            # pressure-sensor step the force check); the flow decision names the type, and
            # the force check adds its bit after it if it is still beyond
            continue
        if cnt[i] >= need and not code & bit:
            if i < 3:
                pend = int(al[AL_PEND])
                if not pend & bit:
                    al[AL_PEND] = float(pend | bit)
                    if al[AL_PEND_T] < 0.0:
                        al[AL_PEND_T] = t
                continue
            al[AL_CODE] = float(code | bit)
            if al[AL_FIRST] < 0.0:
                al[AL_FIRST] = float(i)
                al[AL_T] = t
    # the flow decision: only the named bit (the lowest bit of alarm_code at the alarm is
    # the isolated type, eha_analysis.faults); never in the step a sensor check raised it
    if al[AL_PEND_T] >= 0.0 and t - al[AL_PEND_T] >= thr[9] - 1e-9 and not (
            al[AL_FIRST] >= 0.0 and al[AL_T] == t):
        # confirmation: only a hypothesis whose estimate is still beyond its threshold
        # may be named; none (a transient excursion, e.g. a held-out trajectory's fast
        # move): the pending state is dropped and the baselines learn again
        best, score = -1, -1.0
        for i in range(3):
            if res[i] > thr[2 + i] and res[5 + i] > score:
                best, score = i, res[5 + i]
        # the saturated valve: valve bias won, but the commanded-flow LOE hypothesis
        # (res[8:10]: -Q_nom changes sign with u, psi does not) has its 1 - rho beyond the
        # LOE threshold and explains monitor.cmd_ratio times the bias' sum of squares (it
        # echoes the controller's compensation of any flow fault, so it must win by that
        # much); not against a leak: with the piston stopped the valve's flow is the leak's,
        # and -Q_nom fits a large leak up to 1.5 x better than phi (ideal, proposed)
        if best == 2 and thr[11] > 0.0 and res[8] > thr[3] and res[9] > thr[11] * score:
            best = 1
        al[AL_PEND] = 0.0
        al[AL_PEND_T] = -1.0
        if best < 0:
            return
        al[AL_CODE] = float(int(al[AL_CODE]) | 1 << best)
        if al[AL_FIRST] < 0.0:
            al[AL_FIRST] = float(best)
            al[AL_T] = t
