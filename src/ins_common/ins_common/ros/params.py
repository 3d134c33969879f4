"""Declaring a node's parameters once: typed, described, range-checked, defaults from config.

Each node lists its parameters as :class:`Param` specs; the defaults come from the node's YAML in
``config/`` (the single copy of every default). :func:`declare_parameters` checks that the spec
and the file agree, declares every parameter with a descriptor (type, description, range,
read-only) so ``ros2 param describe`` shows it, applies the overrides given on the command line
or in a params file, and validates the result. A parameter given that the node does not have
(a misspelt name) is refused too. A bad value raises :class:`ConfigError` naming the
parameter, so the node stops at start with one line instead of running on a silent fallback.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from typing import Any

from rclpy.exceptions import (
    InvalidParameterTypeException,
    InvalidParameterValueException,
    ParameterUninitializedException,
)
from rclpy.node import Node

from ins_common.config import load_node_params
from ins_common.errors import ConfigError
from ins_common.params import TYPE_NAMES, Param, validate_value

__all__ = ["Param", "declare_parameters", "unknown_overrides", "validate_value"]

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
                f"parameter '{spec.name}' must be a {TYPE_NAMES[spec.kind]}"
                + (" (write it with a decimal point, e.g. 300.0)" if spec.kind is float else "")
            ) from None
        except InvalidParameterValueException as exc:
            raise ConfigError(f"parameter '{spec.name}': {exc}".split("\n")[0]) from None
        except ParameterUninitializedException:
            raise ConfigError(f"parameter '{spec.name}' has no value") from None
        values[spec.name] = validate_value(spec, value)
    unknown = unknown_overrides(node)
    if unknown:
        raise ConfigError(
            f"unknown parameter{'s' if len(unknown) > 1 else ''} {', '.join(unknown)} "
            f"(given on the command line or in a params file; this node has: "
            f"{', '.join(sorted(spec_names))})")
    return values


def unknown_overrides(node: Node) -> list[str]:
    """Names given to ``node`` (``-p``, ``--params-file``, ``parameter_overrides``) that it has
    not declared: a misspelt parameter must stop the node, not be ignored."""
    overrides = getattr(node, "_parameter_overrides", {}) or {}
    return sorted(name for name in overrides if not node.has_parameter(name))
