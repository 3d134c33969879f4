"""Declaring a node's parameters once: typed, described, range-checked, defaults from config.

Each node lists its parameters as :class:`Param` specs; the defaults come from the node's YAML in
``config/`` (the single copy of every default). :func:`declare_parameters` checks that the spec
and the file agree, declares every parameter with a descriptor (type, description, range,
read-only) so ``ros2 param describe`` shows it, applies the overrides given on the command line
or in a params file, and validates the result. A bad value raises :class:`ConfigError` naming the
parameter, so the node stops at start with one line instead of running on a silent fallback.
"""

from __future__ import annotations

import math
import os
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor, ParameterType
from rclpy.exceptions import (
    InvalidParameterTypeException,
    InvalidParameterValueException,
    ParameterUninitializedException,
)
from rclpy.node import Node

from ins_common.config import load_node_params
from ins_common.errors import ConfigError

__all__ = ["Param", "declare_parameters", "validate_value"]

_ROS_TYPES: dict[type, int] = {
    bool: ParameterType.PARAMETER_BOOL,
    int: ParameterType.PARAMETER_INTEGER,
    float: ParameterType.PARAMETER_DOUBLE,
    str: ParameterType.PARAMETER_STRING,
    list: ParameterType.PARAMETER_DOUBLE_ARRAY,
}
_TYPE_NAMES = {bool: "bool", int: "integer", float: "double", str: "string",
               list: "list of doubles"}


@dataclass(frozen=True)
class Param:
    """Specification of one parameter (its default lives in the node's config file)."""

    name: str
    kind: type
    description: str
    min: float | None = None
    max: float | None = None
    choices: tuple[str, ...] | None = None
    read_only: bool = True

    def descriptor(self) -> ParameterDescriptor:
        d = ParameterDescriptor(
            name=self.name,
            type=_ROS_TYPES[self.kind],
            description=self.description,
            read_only=self.read_only,
        )
        if self.choices:
            d.additional_constraints = "one of: " + ", ".join(self.choices)
        if self.kind is float and self.min is not None and self.max is not None:
            d.floating_point_range = [
                FloatingPointRange(from_value=float(self.min), to_value=float(self.max), step=0.0)
            ]
        if self.kind is int and self.min is not None and self.max is not None:
            d.integer_range = [
                IntegerRange(from_value=int(self.min), to_value=int(self.max), step=1)
            ]
        return d


def validate_value(spec: Param, value: Any) -> Any:
    """Check ``value`` against ``spec``; returns it normalised or raises :class:`ConfigError`."""
    name = spec.name
    if spec.kind is float and isinstance(value, int) and not isinstance(value, bool):
        value = float(value)
    if spec.kind is list:
        if not isinstance(value, (list, tuple)) or not all(
            isinstance(v, (int, float)) and not isinstance(v, bool) for v in value
        ):
            raise ConfigError(f"parameter '{name}' must be a list of numbers, got {value!r}")
        return [float(v) for v in value]
    if not isinstance(value, spec.kind) or (spec.kind is int and isinstance(value, bool)):
        raise ConfigError(
            f"parameter '{name}' must be a {_TYPE_NAMES[spec.kind]}, got {value!r}"
        )
    if isinstance(value, (int, float)) and not isinstance(value, bool):
        if isinstance(value, float) and not math.isfinite(value):
            raise ConfigError(f"parameter '{name}' must be finite, got {value!r}")
        if spec.min is not None and value < spec.min:
            raise ConfigError(f"parameter '{name}' = {value} is below its minimum {spec.min}")
        if spec.max is not None and value > spec.max:
            raise ConfigError(f"parameter '{name}' = {value} is above its maximum {spec.max}")
    if spec.choices is not None and value not in spec.choices:
        raise ConfigError(
            f"parameter '{name}' = {value!r} is not one of: {', '.join(spec.choices)}"
        )
    return value


def declare_parameters(
    node: Node, specs: Sequence[Param], defaults_file: str | os.PathLike[str]
) -> dict[str, Any]:
    """Declare ``specs`` on ``node`` with defaults from ``defaults_file``; return the values."""
    defaults = load_node_params(defaults_file)
    spec_names = {s.name for s in specs}
    missing = sorted(spec_names - defaults.keys())
    unknown = sorted(defaults.keys() - spec_names)
    if missing or unknown:
        raise ConfigError(
            f"{defaults_file}: parameters and config disagree"
            + (f"; no default for: {', '.join(missing)}" if missing else "")
            + (f"; unknown keys: {', '.join(unknown)}" if unknown else "")
        )
    values: dict[str, Any] = {}
    for spec in specs:
        default = validate_value(spec, defaults[spec.name])
        try:
            node.declare_parameter(spec.name, default, spec.descriptor())
            value = node.get_parameter(spec.name).value
        except InvalidParameterTypeException:
            raise ConfigError(
                f"parameter '{spec.name}' must be a {_TYPE_NAMES[spec.kind]}"
                + (" (write it with a decimal point, e.g. 300.0)" if spec.kind is float else "")
            ) from None
        except InvalidParameterValueException as exc:
            raise ConfigError(f"parameter '{spec.name}': {exc}".split("\n")[0]) from None
        except ParameterUninitializedException:
            raise ConfigError(f"parameter '{spec.name}' has no value") from None
        values[spec.name] = validate_value(spec, value)
    return values
