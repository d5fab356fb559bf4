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

    def validate(self):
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
    def t_fault(self):
        return None if self.fault is None else self.fault.t0

    @property
    def steps(self):
        return int(round(self.duration / self.Ts))


def get_scenario(trajectory, case):
    if case not in registry.CASES:
        raise ValueError(f'unknown case {case!r} (choose from {CASES})')
    c = registry.CASES[case]
    fault = None
    if c.fault == 'leakage':
        fp = dict(c.fault_parameters)
        fault = FaultSpec(c.t0, fp['alpha'], fp['cf0'])
    return Scenario(trajectory=trajectory, case=case, fault=fault).validate()
