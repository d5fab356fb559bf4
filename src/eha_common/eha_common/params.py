"""Parameter rows (name, default, description, range or choices): pure data, no ROS.

The block table (:mod:`eha_common.blocks`) lists which block owns which rows; the ROS shell
(:mod:`eha_common.node_params`) declares them with descriptors; the CLI checks values against
the same rows before it starts anything.
"""

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

#: a block's parameter values by row name (float, int, bool or str each)
Values = Mapping[str, Any]


@dataclass(frozen=True)
class ParamSpec:
    name: str
    default: Any  # a ROS parameter value: bool, int, float, str or a list of one of them
    description: str
    min: float | None = None
    max: float | None = None
    choices: tuple[Any, ...] | None = None
    read_only: bool = False

    def check(self, value: object) -> str | None:
        """Reason the value is not acceptable, or None."""
        if isinstance(self.default, bool):
            return None if isinstance(value, bool) else f'{self.name} must be a bool'
        if isinstance(self.default, (int, float)) and not isinstance(self.default, bool):
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                return f'{self.name} must be a number'
            if not math.isfinite(value):
                return f'{self.name} must be finite, got {value}'
            if self.min is not None and value < self.min:
                return f'{self.name} must be >= {self.min}, got {value}'
            if self.max is not None and value > self.max:
                return f'{self.name} must be <= {self.max}, got {value}'
        if self.choices is not None and value not in self.choices:
            return f'{self.name} must be one of {list(self.choices)}, got {value!r}'
        return None


class ParameterError(ValueError):
    """A parameter given at start-up is not acceptable."""


#: rows every block has
COMMON_PARAMS = (
    ParamSpec('mode', 'lockstep', 'Timing mode: lockstep (wait for every input of the step, '
              'deterministic) or realtime (use the latest inputs at once).',
              choices=('lockstep', 'realtime'), read_only=True),
    ParamSpec('control_period', 0.001, 'Control period Ts [s]; stamps are k * Ts.',
              min=1e-5, max=1.0, read_only=True),
    ParamSpec('startup.extra_subscribers', 0, 'Readers besides the control chain expected on '
              'every sampled topic before the first step (1 when a recorder runs): the start '
              'barrier.', min=0, max=100, read_only=True),
    ParamSpec('record.spool_dir', '', 'Processes layout, recording: the directory where this '
              'node appends every sample it publishes to a file of its own, which the recorder '
              'merges into the bag (lossless by construction; eha_common.spool); empty: the '
              'recorder subscribes to the topics instead.', read_only=True),
    ParamSpec('realtime.stale_periods', 5, 'Realtime: an input this many periods old is '
              'stale: warned at once, and the force loop commands its safe output (valve 0) '
              'from that step on (5: on two cores the processes layout delivers some inputs '
              '2-3 periods late in normal operation).', min=1, max=100000, read_only=True),
    ParamSpec('startup.timeout', 30.0, 'Wall-clock seconds to wait for the start barrier '
              '(every expected reader matched) before giving up with an error naming what is '
              'missing.', min=0.0, max=3600.0, read_only=True),
)
