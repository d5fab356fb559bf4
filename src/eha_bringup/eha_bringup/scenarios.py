"""Canonical scenarios (paper-notes section 4), built from the registry's trajectories and
cases (eha_common.registry)."""

import math
from dataclasses import dataclass, field

from eha_plant.disturbance import LumpedDisturbance

from eha_common import registry

TRAJECTORIES = registry.TRAJECTORIES
CASES = registry.CASE_NAMES


@dataclass(frozen=True)
class FaultSpec:
    t0: float
    alpha: float
    cf0: float


@dataclass(frozen=True)
class Scenario:
    trajectory: str
    case: str
    duration: float = 30.0
    Ts: float = 1e-3
    substeps: int = 50
    disturbance: LumpedDisturbance = field(default_factory=LumpedDisturbance)
    fault: FaultSpec | None = None
    #: (plant row, value) pairs of a scheduled actuator or sensor fault (``faults.<type>.*``)
    staged: tuple[tuple[str, float], ...] = ()
    #: the factor on the case's fault magnitudes (registry.fault_rows; 0: the fault-free twin)
    severity: float = 1.0

    def validate(self) -> 'Scenario':
        if self.trajectory not in TRAJECTORIES:
            raise ValueError(f'unknown trajectory {self.trajectory!r} (choose from {TRAJECTORIES})')
        for name in ('duration', 'Ts'):
            x = getattr(self, name)
            if not isinstance(x, (int, float)) or not math.isfinite(x) or x <= 0:
                raise ValueError(f'scenario {name} must be finite and > 0, got {x!r}')
        if not isinstance(self.substeps, int) or self.substeps < 1:
            raise ValueError(f'scenario substeps must be an integer >= 1, got {self.substeps!r}')
        self.disturbance.validate()
        if self.fault is not None:
            f = self.fault
            if not (math.isfinite(f.t0) and f.t0 >= 0 and math.isfinite(f.alpha) and f.alpha > 0
                    and math.isfinite(f.cf0) and f.cf0 >= 0):
                raise ValueError(f'bad fault specification {f!r}')
        return self

    @property
    def t_fault(self) -> float | None:
        """The scheduled onset [s] of the scenario's fault, or None."""
        if self.fault is not None:
            return self.fault.t0
        onsets = [v for row, v in self.staged if row.endswith('.t0') and v >= 0]
        return min(onsets) if onsets else None

    @property
    def steps(self) -> int:
        return int(round(self.duration / self.Ts))


def get_scenario(trajectory: str, case: str, severity: float = 1.0) -> Scenario:
    """The canonical scenario of ``trajectory`` and ``case``, its fault's magnitudes scaled by
    ``severity`` (registry.fault_rows: 0 is the fault-free twin, the same run as case1)."""
    if case not in registry.CASES:
        raise ValueError(f'unknown case {case!r} (choose from {CASES})')
    rows = registry.fault_rows(case, severity)
    fault: FaultSpec | None = None
    staged: tuple[tuple[str, float], ...] = ()
    if registry.CASES[case].fault == 'leakage' and rows:
        fault = FaultSpec(rows['fault.t0'], rows['fault.alpha'], rows['fault.cf0'])
    elif rows:
        staged = tuple(rows.items())
    return Scenario(trajectory=trajectory, case=case, fault=fault, staged=staged,
                    severity=float(severity)).validate()
