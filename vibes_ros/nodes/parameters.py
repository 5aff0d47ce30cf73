"""Declare a node's parameters in one place and validate live changes before they apply.

Each node lists its parameters as :class:`Spec` entries (default, description, range, choices,
whether it may change while running) and a ``build(values) -> frozen dataclass`` function that
turns the flat name -> value mapping into the configuration the core consumes. A
:class:`ParameterSet` declares them with descriptors (so ``ros2 param describe`` and
``vibes param list`` show ranges), rejects invalid sets with a reason while keeping the old value,
and hands the new frozen configuration to the node's ``apply`` callback after a set succeeds.
"""

from dataclasses import dataclass

from rclpy.exceptions import ParameterUninitializedException
from rcl_interfaces.msg import (
    FloatingPointRange, IntegerRange, ParameterDescriptor, SetParametersResult)


class ParameterError(ValueError):
    """A parameter value that a node cannot use (bad choice, inconsistent combination)."""


@dataclass(frozen=True)
class Spec:
    """One declared parameter: name, default (its type fixes the parameter's type), constraints."""

    name: str
    default: object
    description: str
    low: float = None
    high: float = None
    choices: tuple = ()
    live: bool = True
    #: Parameter type for an empty-list default, whose type ROS cannot infer.
    empty_type: object = None

    def descriptor(self):
        """Return the ROS descriptor carrying the description, range and read-only flag."""
        constraints = f'one of {list(self.choices)}' if self.choices else ''
        descriptor = ParameterDescriptor(
            name=self.name, description=self.description, read_only=not self.live,
            additional_constraints=constraints)
        if self.low is not None or self.high is not None:
            if isinstance(self.default, bool) or not isinstance(self.default, (int, float)):
                raise TypeError(f'parameter {self.name!r}: a range needs a numeric default')
            if isinstance(self.default, int):
                descriptor.integer_range = [IntegerRange(
                    from_value=int(self.low), to_value=int(self.high), step=1)]
            else:
                descriptor.floating_point_range = [FloatingPointRange(
                    from_value=float(self.low), to_value=float(self.high), step=0.0)]
        return descriptor

    def check(self, value):
        """Raise :class:`ParameterError` when ``value`` is not among the allowed choices."""
        if self.choices and value not in self.choices:
            message = f'{self.name} must be one of {list(self.choices)}, not {value!r}'
            raise ParameterError(message)


def _value(parameter, spec):
    """Return a parameter's value, an empty list for an array declared without a value."""
    value = parameter.value
    return list(spec.default) if value is None else value


def _current(node, spec):
    """Return the value a node holds for ``spec`` after declaration (overrides applied)."""
    try:
        return _value(node.get_parameter(spec.name), spec)
    except ParameterUninitializedException:
        return list(spec.default)


class ParameterSet:
    """A node's declared parameters, their validated configuration and live updates.

    ``build(values)`` maps ``{name: value}`` to a frozen configuration and raises ValueError
    (or :class:`ParameterError`) for an unusable combination; ``apply(config)`` is called after
    every successful set with the new configuration.
    """

    def __init__(self, node, specs, build, apply=None):
        self._node = node
        self._specs = {spec.name: spec for spec in specs}
        self._build = build
        self._apply = apply
        self._pending = None
        for spec in specs:
            default = spec.empty_type if spec.empty_type is not None else spec.default
            node.declare_parameter(spec.name, default, spec.descriptor())
        self.values = {name: _current(node, spec) for name, spec in self._specs.items()}
        for name, value in self.values.items():
            self._specs[name].check(value)
        # An unusable start-up configuration stops the node with the reason, before any topic.
        self.config = build(dict(self.values))
        node.add_on_set_parameters_callback(self._validate)
        node.add_post_set_parameters_callback(self._commit)

    def _validate(self, parameters):
        """Accept a set only if every value passes its checks and the whole builds."""
        candidate = dict(self.values)
        try:
            for parameter in parameters:
                spec = self._specs.get(parameter.name)
                if spec is None:
                    continue
                value = _value(parameter, spec)
                spec.check(value)
                candidate[parameter.name] = value
            config = self._build(candidate)
        except (ValueError, TypeError) as error:
            reason = str(error)
            self._node.get_logger().warning(f'rejected parameter change: {reason}')
            return SetParametersResult(successful=False, reason=reason)
        self._pending = (candidate, config)
        return SetParametersResult(successful=True)

    def _commit(self, parameters):
        """Adopt the configuration validated for this set and hand it to the node."""
        if self._pending is None:
            return
        self.values, self.config = self._pending
        self._pending = None
        names = ', '.join(f'{p.name}={p.value!r}' for p in parameters)
        self._node.get_logger().info(f'parameters changed: {names}')
        if self._apply is not None:
            self._apply(self.config)
