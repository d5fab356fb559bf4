"""Declared, described and validated ROS parameters for the EHA nodes.

:func:`declare` declares :class:`~eha_common.params.ParamSpec` rows with descriptors (so
``ros2 param describe`` shows the description and range), and installs one on-set callback
that rejects, with a reason and without changing anything, any value that is non-finite, out
of range, not one of the choices, or refused by the node's own cross-parameter check.
"""

from collections.abc import Callable, Sequence
from typing import TYPE_CHECKING, Any

from rcl_interfaces.msg import (
    FloatingPointRange,
    IntegerRange,
    ParameterDescriptor,
    SetParametersResult,
)

from eha_common.params import ParameterError as ParameterError  # re-exported
from eha_common.params import ParamSpec

if TYPE_CHECKING:                  # the mixin's methods are those of an rclpy Node
    from rclpy.node import Node as _NodeBase
else:
    _NodeBase = object

#: a check of a complete candidate set of values: the reason it is refused, or None
Validate = Callable[[dict[str, Any]], str | None]


def descriptor(spec: ParamSpec) -> ParameterDescriptor:
    """The rcl_interfaces ParameterDescriptor of a ParamSpec."""
    d = ParameterDescriptor(description=spec.description, read_only=spec.read_only)
    if spec.choices is not None:
        d.additional_constraints = 'one of: ' + ', '.join(map(str, spec.choices))
    if isinstance(spec.default, float) and (spec.min is not None or spec.max is not None):
        d.floating_point_range = [FloatingPointRange(
            from_value=float(spec.min if spec.min is not None else -1e300),
            to_value=float(spec.max if spec.max is not None else 1e300), step=0.0)]
    elif (isinstance(spec.default, int) and not isinstance(spec.default, bool)
          and (spec.min is not None or spec.max is not None)):
        d.integer_range = [IntegerRange(
            from_value=int(spec.min if spec.min is not None else -(2 ** 62)),
            to_value=int(spec.max if spec.max is not None else 2 ** 62), step=1)]
    return d


class NamedUndeclared(_NodeBase):
    """Node mixin: a set of an undeclared parameter (``ros2 param set /node nope 1``) is
    refused with a reason that names it and the node (rclpy's own says "...: []")."""

    def set_parameters_atomically(self, parameter_list: list[Any]) -> Any:
        missing = [p.name for p in parameter_list if not self.has_parameter(p.name)]
        if missing:
            return SetParametersResult(
                successful=False,
                reason=f'parameter {", ".join(repr(m) for m in missing)} is not declared on '
                       f'{self.get_fully_qualified_name()} (ros2 param list '
                       f'{self.get_fully_qualified_name()} shows what is)')
        return super().set_parameters_atomically(parameter_list)


def validator(build: Callable[[dict[str, Any]], object]) -> Validate:
    """A ``validate`` for :func:`declare`: ``build(values)`` raises ValueError to refuse."""
    def validate(values: dict[str, Any]) -> str | None:
        try:
            build(values)
        except (ValueError, TypeError) as exc:
            return str(exc)
        return None
    return validate


def declare(node: Any, specs: Sequence[ParamSpec], validate: Validate | None = None,
            on_change: Callable[[dict[str, Any]], object] | None = None) -> dict[str, Any]:
    """Declare ``specs`` on ``node``; return {name: value}.

    One layer of validation: rclpy's descriptors reject wrong types, out-of-range values
    and NaN (ranged doubles) and read-only changes, at start-up and live; the pre-set
    callback adds what they cannot express, the choices of a string row and
    ``validate(values) -> str | None``, a check of the complete candidate set (e.g. by
    building the core); ``on_change(values)`` applies an accepted live change from rclpy's
    post-set callback. Start-up values that fail raise :class:`ParameterError`.
    """
    by_name = {s.name: s for s in specs}
    values: dict[str, Any] = {}
    for s in specs:
        try:
            p = node.declare_parameter(s.name, s.default, descriptor(s))
        except Exception as exc:  # rclpy's own exception types for bad overrides
            raise ParameterError(f'parameter {s.name}: {exc}') from None
        reason = s.check(p.value)
        if reason:
            raise ParameterError(reason)
        values[s.name] = p.value
    if validate is not None:
        reason = validate(values)
        if reason:
            raise ParameterError(reason)

    def check_set(params: list[Any]) -> SetParametersResult:
        candidate = dict(values)
        for p in params:
            spec = by_name.get(p.name)
            if spec is None:
                continue  # use_sim_time and other rclpy parameters
            if spec.choices is not None and p.value not in spec.choices:
                return SetParametersResult(successful=False, reason=spec.check(p.value))
            candidate[p.name] = p.value
        reason = validate(candidate) if validate is not None else None
        return SetParametersResult(successful=reason is None, reason=reason or '')

    def post_set(params: list[Any]) -> None:
        changed = {p.name: p.value for p in params
                   if p.name in by_name and values.get(p.name) != p.value}
        values.update(changed)
        if changed and on_change is not None:
            on_change(dict(values))

    node.add_on_set_parameters_callback(check_set)
    node.add_post_set_parameters_callback(post_set)
    return values
