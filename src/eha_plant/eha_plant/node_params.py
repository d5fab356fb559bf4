"""Declared, described and validated ROS parameters for the EHA nodes.

Each node lists its parameters as :class:`ParamSpec` rows (name, default, description,
range or choices). :func:`declare` declares them with descriptors (so ``ros2 param describe``
shows the description and range), and installs one on-set callback that rejects, with a
reason and without changing anything, any value that is non-finite, out of range, not one
of the choices, or refused by the node's own cross-parameter check.
"""

import math
from dataclasses import dataclass

from rcl_interfaces.msg import (
    FloatingPointRange,
    IntegerRange,
    ParameterDescriptor,
    SetParametersResult,
)

from eha_plant.parameters import PlantParameters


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

    def descriptor(self):
        d = ParameterDescriptor(description=self.description, read_only=self.read_only)
        if self.choices is not None:
            d.additional_constraints = 'one of: ' + ', '.join(map(str, self.choices))
        if isinstance(self.default, float) and (self.min is not None or self.max is not None):
            d.floating_point_range = [FloatingPointRange(
                from_value=float(self.min if self.min is not None else -1e300),
                to_value=float(self.max if self.max is not None else 1e300), step=0.0)]
        elif (isinstance(self.default, int) and not isinstance(self.default, bool)
              and (self.min is not None or self.max is not None)):
            d.integer_range = [IntegerRange(
                from_value=int(self.min if self.min is not None else -(2 ** 62)),
                to_value=int(self.max if self.max is not None else 2 ** 62), step=1)]
        return d


class ParameterError(ValueError):
    """A parameter given at start-up is not acceptable."""


def validator(build):
    """A ``validate`` for :func:`declare`: ``build(values)`` raises ValueError to refuse."""
    def validate(values):
        try:
            build(values)
        except ValueError as exc:
            return str(exc)
        return None
    return validate


def declare(node, specs, validate=None, on_change=None):
    """Declare ``specs`` on ``node``; return {name: value}.

    ``validate(values) -> str | None`` checks a complete candidate set of values (e.g. by
    building the core dataclass); ``on_change(values)`` applies an accepted live change.
    Start-up values that fail raise :class:`ParameterError` with the reason.
    """
    by_name = {s.name: s for s in specs}
    values = {}
    for s in specs:
        # integers given for float parameters (YAML "1") are fine: let rclpy coerce them
        try:
            p = node.declare_parameter(s.name, s.default, s.descriptor())
        except Exception as exc:  # rclpy raises its own exception types for bad overrides
            raise ParameterError(f'parameter {s.name}: {exc}') from None
        value = p.value
        if isinstance(s.default, float) and isinstance(value, int) and not isinstance(value, bool):
            value = float(value)
        reason = s.check(value)
        if reason:
            raise ParameterError(reason)
        values[s.name] = value
    if validate is not None:
        reason = validate(values)
        if reason:
            raise ParameterError(reason)

    def callback(params):
        candidate = dict(values)
        for p in params:
            spec = by_name.get(p.name)
            if spec is None:
                continue  # use_sim_time and other rclpy parameters
            value = p.value
            if isinstance(spec.default, float) and isinstance(value, int) \
                    and not isinstance(value, bool):
                value = float(value)
            reason = spec.check(value)
            if reason:
                return SetParametersResult(successful=False, reason=reason)
            candidate[p.name] = value
        if validate is not None:
            reason = validate(candidate)
            if reason:
                return SetParametersResult(successful=False, reason=reason)
        changed = {k: v for k, v in candidate.items() if values.get(k) != v}
        values.update(candidate)
        if changed and on_change is not None:
            on_change(dict(values))
        return SetParametersResult(successful=True)

    node.add_on_set_parameters_callback(callback)
    return values


_T1 = PlantParameters()

#: The plant's physical parameters (Table 1 + C0). The plant node simulates with them; the
#: observers and loops use them as their nominal model (one YAML entry serves all nodes).
PLANT_MODEL_PARAMS = (
    ParamSpec('plant.beta_e', _T1.beta_e, 'Effective bulk modulus beta_e [Pa] (Table 1).',
              min=1e6, max=1e11),
    ParamSpec('plant.ks', _T1.ks, 'Valve flow gain ks [m^3/s/V/Pa^0.5] (Table 1).',
              min=1e-12, max=1e-4),
    ParamSpec('plant.kb', _T1.kb, 'Viscous damping kb [N s/m] (Table 1).', min=1e-6, max=1e7),
    ParamSpec('plant.m', _T1.m, 'Moving mass m [kg] (Table 1).', min=1e-3, max=1e5),
    ParamSpec('plant.A', _T1.A, 'Piston area A [m^2] (Table 1).', min=1e-6, max=1.0),
    ParamSpec('plant.Ps', _T1.Ps, 'Supply pressure Ps [Pa] (Table 1).', min=1e5, max=1e9),
    ParamSpec('plant.Vc', _T1.Vc, 'Control volume Vc [m^3] (Table 1).', min=1e-8, max=1.0),
    ParamSpec('plant.Pr', _T1.Pr, 'Return pressure Pr [Pa] (Table 1; eq. 2 does not use it).',
              min=1.0, max=1e8),
    ParamSpec('plant.C0', _T1.C0, 'Nominal internal leakage C0 [m^3/(s Pa)].',
              min=1e-20, max=1e-6),
)


def plant_parameters(values):
    """PlantParameters from the ``plant.*`` entries of a parameter dict (validated)."""
    return PlantParameters(**{k.split('.', 1)[1]: v for k, v in values.items()
                              if k.startswith('plant.')}).validate()
