"""Declared, described and validated ROS parameters for the EHA nodes.

:func:`declare` declares :class:`~eha_common.params.ParamSpec` rows with descriptors (so
``ros2 param describe`` shows the description and range), and installs one on-set callback
that rejects, with a reason and without changing anything, any value that is non-finite, out
of range, not one of the choices, or refused by the node's own cross-parameter check.
"""

from rcl_interfaces.msg import (
    FloatingPointRange,
    IntegerRange,
    ParameterDescriptor,
    SetParametersResult,
)

from eha_common.params import ParameterError, ParamSpec  # noqa: F401 - re-exported


def descriptor(spec):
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
            p = node.declare_parameter(s.name, s.default, descriptor(s))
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
