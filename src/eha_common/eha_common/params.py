"""Parameter rows (name, default, description, range or choices): pure data, no ROS.

The block table (:mod:`eha_common.blocks`) lists which block owns which rows; the ROS shell
(:mod:`eha_common.ros_params`) declares them with descriptors; the CLI checks values against
the same rows before it starts anything.
"""

import math
from dataclasses import dataclass


@dataclass(frozen=True)
class ParamSpec:
    name: str
    default: object
    description: str
    min: float | None = None
    max: float | None = None
    choices: tuple | None = None
    read_only: bool = False

    def check(self, value):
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
