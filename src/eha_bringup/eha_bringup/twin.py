"""A run with a fault and its fault-free twin (issue 20 item 1; docs/faults.md section 4).

The twin is the same run (controller, trajectory, gains, profile sections with their seed,
duration) at fault severity 0 (``registry.fault_rows``: no fault scheduled, the same run as
case1). Both run on the jitted engine (the Python engine where the kernel does not cover the
run) and are scored by ``eha_analysis.paired`` from the case's scheduled onset, which a
severity-0 run keeps as its reference time (the twin scored against itself: degradation 1,
recovery 0 s).
"""

from collections.abc import Iterable, Mapping
from typing import Any, cast

import numpy as np
from eha_analysis.paired import paired_scores
from eha_controller.gains import ControllerGains

from eha_bringup import jit_engine
from eha_bringup.engine import SimResult
from eha_bringup.scenarios import get_scenario
from eha_common import registry

#: section sets applied after a run's own (system.profile_sections and the like)
SectionSets = Iterable[Mapping[str, Mapping[str, Any]]]


def onset(case: str) -> float | None:
    """The case's scheduled fault onset [s], or None for a case without a fault."""
    c = registry.CASES[case]
    if c.fault is None:
        return None
    assert c.t0 is not None         # a case with a fault schedules its onset
    return float(c.t0)


def run_case(controller: str, trajectory: str, case: str, severity: float = 1.0,
             gains: ControllerGains | None = None, duration: float | None = None,
             sections: SectionSets = (), monitor: bool = False) -> SimResult:
    """SimResult of one run of ``case`` at ``severity`` (``monitor``: with the fault
    monitor's outputs, jit_engine.run); FloatingPointError if it diverges."""
    return jit_engine.run(controller, get_scenario(trajectory, case, severity), gains,
                          duration, sections=tuple(cast(dict[str, Any], s) for s in sections),
                          monitor=monitor)


def alarm_outcome(data: Mapping[str, Any], t_fault: float | None,
                  fault: str | None) -> dict[str, Any]:
    """{false_alarm, t_alarm, delay, isolated, correct} of one run's monitor outputs: the
    first sample with ``alarm`` set, the isolated type (lowest bit of alarm_code there)."""
    on = np.nonzero(np.asarray(data['alarm']) > 0.5)[0]
    if not on.size:
        return {'false_alarm': False, 't_alarm': None, 'delay': None, 'isolated': None,
                'correct': False}
    k = int(on[0])
    t_a = float(data['t'][k])
    names = registry.fault_names(int(data['alarm_code'][k]))
    isolated = names[0] if names else None
    if t_fault is None or t_a < t_fault:
        return {'false_alarm': True, 't_alarm': t_a, 'delay': None, 'isolated': isolated,
                'correct': False}
    return {'false_alarm': False, 't_alarm': t_a, 'delay': t_a - float(t_fault),
            'isolated': isolated, 'correct': isolated == fault}


def detection(result: SimResult, t_onset: float | None) -> dict[str, Any] | None:
    """{'t_alarm', 'detection_delay', 'isolated'} of a run with the monitor's outputs
    (docs/faults.md section 4; :func:`alarm_outcome`: the delay is None for an alarm before
    the onset), or None without them."""
    if 'alarm' not in result.data:
        return None
    o = alarm_outcome(result.data, t_onset, None)
    return {'t_alarm': o['t_alarm'], 'detection_delay': o['delay'], 'isolated': o['isolated']}


def score(result: SimResult, twin: SimResult, t_onset: float | None,
          t_end: float | None = None) -> dict[str, Any] | None:
    """Paired scores (eha_analysis.paired.paired_scores) of ``result`` against ``twin``, or
    None when the onset is not inside the run."""
    t = np.asarray(result.t)
    if t_onset is None or t.size == 0 or t_onset > t[-1]:
        return None
    if not np.array_equal(t, np.asarray(twin.t)):
        raise ValueError('paired scoring: the run and its twin are not sampled alike')
    return paired_scores(t, result.e, twin.e, t_onset, t_end)


def run_with_twin(controller: str, trajectory: str, case: str, severity: float = 1.0,
                  gains: ControllerGains | None = None, duration: float | None = None,
                  sections: SectionSets = ()) -> tuple[SimResult, dict[str, Any] | None]:
    """(SimResult, paired scores or None): the run at ``severity`` scored against its twin
    (severity 0), which the engine runs too. None for a case without a fault or a run that
    ends before the onset."""
    result = run_case(controller, trajectory, case, severity, gains, duration, sections,
                      monitor=True)
    t0 = onset(case)
    if t0 is None:
        return result, None
    twin = run_case(controller, trajectory, case, 0.0, gains, duration, sections)
    return result, score(result, twin, t0)
