"""Declaring node parameters from one table and validating every change.

A node lists its parameters once as :class:`ParameterSpec` rows. They are
declared with descriptors (description, range, constraints) and every
change, at start-up or at run time, is validated by building the node's
frozen core configuration from the candidate values: the core validators
produce the message (naming the parameter, the value and what is allowed),
a rejected change leaves the node running with its old values. The
descriptor's range is the one the configuration accepts: a ROS range is
closed, so when the core refuses an end of ``low``/``high`` (an open
interval, e.g. a period > 0) the interval goes into the descriptor's
constraints as text instead, and a set there gets the core's message.
``ros2 param describe`` never offers a bound that a set then rejects.
"""
from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, Callable

from rcl_interfaces.msg import (
    FloatingPointRange,
    IntegerRange,
    ParameterDescriptor,
    SetParametersResult,
)
from rclpy.node import Node
from rclpy.parameter import Parameter

from ..core.validation import ParameterError


@dataclass(frozen=True)
class ParameterSpec:
    """One row of a node's parameter table.

    Parameters
    ----------
    name : str
        ROS parameter name.
    default : bool, int, float, str or list
        Default value; its type is the parameter's type (a float parameter
        also accepts an integer value).
    description : str
        Shown by ``ros2 param describe``; say the unit.
    low, high : float, optional
        Range for the descriptor; whether each end is open is taken from the
        node's configuration (:class:`ParameterTable`).
    constraints : str
        Extra constraints in words, e.g. ``"strictly increasing"``.
    read_only : bool
        True for parameters that only make sense at start-up.
    """

    name: str
    default: Any
    description: str
    low: float | None = None
    high: float | None = None
    constraints: str = ""
    read_only: bool = False

    @property
    def numeric(self) -> bool:
        """Whether the parameter is an int or a float (the kinds a range applies to)."""
        return isinstance(self.default, (int, float)) and not isinstance(self.default, bool)

    def descriptor(self, low_open: bool = False, high_open: bool = False
                   ) -> ParameterDescriptor:
        """The ROS descriptor for this row; ``low_open``/``high_open``: that end excluded."""
        constraints = [self.constraints] if self.constraints else []
        descriptor = ParameterDescriptor(read_only=self.read_only, dynamic_typing=True,
                                         description=self.description)
        if self.numeric and (self.low is not None or self.high is not None):
            low = -math.inf if self.low is None else self.low
            high = math.inf if self.high is None else self.high
            if low_open or high_open:  # not a ROS range: said in words, checked by the core
                left, right = ("(" if low_open else "["), (")" if high_open else "]")
                constraints.append(f"in {left}{low:g}, {high:g}{right}")
            elif isinstance(self.default, int):
                descriptor.integer_range = [IntegerRange(
                    from_value=int(max(low, -2 ** 62)), to_value=int(min(high, 2 ** 62)), step=1)]
            else:
                descriptor.floating_point_range = [FloatingPointRange(
                    from_value=float(low), to_value=float(high), step=0.0)]
        descriptor.additional_constraints = "; ".join(constraints)
        return descriptor

    def coerce(self, value):
        """Check the value's type against the default's; return it in that type."""
        expected = type(self.default)
        if expected is float and isinstance(value, int) and not isinstance(value, bool):
            return float(value)
        if expected is list:
            # rclpy hands array values set at run time over as array.array
            if isinstance(value, (str, bytes)) or not isinstance(value, Sequence):
                raise ParameterError(f"{self.name} must be a list, got {value!r}")
            return list(value)
        if not isinstance(value, expected) or (expected is int and isinstance(value, bool)):
            raise ParameterError(
                f"{self.name} must be of type {expected.__name__}, got {value!r}")
        return value


class ParameterTable:
    """Declares a node's parameters and keeps a validated configuration.

    Parameters
    ----------
    node : rclpy.node.Node
        The node that owns the parameters.
    specs : sequence of ParameterSpec
        The node's table.
    build : callable
        ``build(values: dict) -> config``: builds the frozen core configuration
        from all parameter values, raising ``ParameterError`` when invalid.
    on_change : callable, optional
        Called with the new configuration after a run-time change is accepted.

    Raises
    ------
    rclpy.exceptions.InvalidParameterValueException
        At construction, when a start-up override has the wrong type or lies
        outside its descriptor's range (the message names the parameter).
    ParameterError
        At construction, when the start-up values together do not build a
        configuration (checked once all are declared).
    """

    def __init__(self, node: Node, specs, build: Callable[[dict], Any],
                 on_change: Callable[[Any], None] | None = None):
        self._node = node
        self._specs = {spec.name: spec for spec in specs}
        self._build = build
        self._on_change = on_change
        self._values = {spec.name: spec.default for spec in specs}
        self._started = False
        node.add_on_set_parameters_callback(self._validate)
        for spec in specs:
            node.declare_parameter(spec.name, spec.default,
                                   spec.descriptor(self._refused(spec, spec.low),
                                                   self._refused(spec, spec.high)))
        self.config = build(dict(self._values))
        self._started = True

    def _refused(self, spec: ParameterSpec, bound) -> bool:
        """Whether the configuration refuses ``spec`` at its own descriptor ``bound``."""
        if bound is None or not spec.numeric or not math.isfinite(bound):
            return False
        try:
            self._build({**self._values, spec.name: spec.coerce(type(spec.default)(bound))})
        except (ParameterError, ValueError, ArithmeticError) as error:
            # a refusal that names another parameter is that one's business
            return not isinstance(error, ParameterError) or spec.name in str(error)
        return False

    @property
    def values(self) -> dict:
        """Current parameter values by name."""
        return dict(self._values)

    def _validate(self, parameters: list[Parameter]) -> SetParametersResult:
        candidate = dict(self._values)
        try:
            for parameter in parameters:
                spec = self._specs.get(parameter.name)
                if spec is None:
                    continue  # e.g. use_sim_time: not ours to check
                if parameter.type_ == Parameter.Type.NOT_SET:
                    raise ParameterError(f"{spec.name} cannot be undeclared")
                candidate[spec.name] = spec.coerce(parameter.value)
            # at start-up the overrides arrive one declaration at a time: the whole
            # set is checked together once all are declared (a parameter may only
            # be valid with a later one, e.g. two-region damage lists)
            config = self._build(candidate) if self._started else None
        except (ParameterError, ValueError) as error:
            return SetParametersResult(successful=False, reason=str(error))
        self._values = candidate
        if self._started:
            self.config = config
            if self._on_change is not None:
                self._on_change(config)
        return SetParametersResult(successful=True)
