"""A node's ROS parameters declared from its table of defaults, and changes to them refused.

The tables and their checks are ROS-free (``SIM_DEFAULTS``, ``RECORDER_DEFAULTS``,
``COMPARE_DEFAULTS`` with :mod:`fourbar_rig.parameters`); this is the one place the nodes turn a
table into declared parameters: every default declared with dynamic typing (a list default as
a string array, the default when not set), an override that names no parameter of the table
(nor one rclpy declares itself, such as use_sim_time) or a value rclpy refuses is one
ConfigError naming it, so the node exits 2 with that line.
"""

__all__ = ['declare_from', 'refuse_fixed']

from collections.abc import Callable, Collection, Mapping, Sequence
from typing import Any

import rclpy.exceptions
from rcl_interfaces.msg import ParameterDescriptor, SetParametersResult
from rclpy.node import Node
from rclpy.parameter import Parameter

from fourbar_rig.errors import ConfigError


def declare_from(node: Node, defaults: Mapping[str, Any],
                 description: Callable[[str, Any], str] | None = None) -> dict[str, Any]:
    """Declare every parameter of ``defaults`` on ``node``; their values by name.
    description(name, default): the text of its descriptor (``ros2 param describe``)."""
    builtin = set(node._parameters)           # rclpy's own, declared before ours
    values: dict[str, Any] = {}
    for name, default in defaults.items():
        try:
            if isinstance(default, list):
                node.declare_parameter(name, Parameter.Type.STRING_ARRAY)
                try:
                    values[name] = list(node.get_parameter(name).value)
                except rclpy.exceptions.ParameterUninitializedException:
                    values[name] = list(default)
            else:
                desc = ParameterDescriptor(dynamic_typing=True, description=(
                    description(name, default) if description else ''))
                values[name] = node.declare_parameter(name, default, desc).value
        except (rclpy.exceptions.InvalidParameterTypeException,
                rclpy.exceptions.InvalidParameterValueException) as exc:
            raise ConfigError(f'parameter {name}: {exc}') from None
    unknown = sorted(set(getattr(node, '_parameter_overrides', {})) - set(defaults) - builtin)
    if unknown:
        raise ConfigError(f'unknown parameter(s) {unknown} for {node.get_name()}; '
                          f'known: {sorted(defaults)}')
    return values


def refuse_fixed(params: Sequence[Parameter], fixed: Collection[str],
                 reason: str) -> SetParametersResult:
    """The answer to a set-parameters request: refused, naming them, if it changes any of
    ``fixed`` (``reason`` follows the names), else accepted."""
    names = [q.name for q in params if q.name in fixed]
    if names:
        return SetParametersResult(successful=False, reason=f'{names} {reason}')
    return SetParametersResult(successful=True)
