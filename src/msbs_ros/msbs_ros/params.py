"""Declared ROS parameters: every one with a type, a default, a description with units, and a range.

A node lists its parameters as :class:`ParamSpec` entries; :class:`ParameterSet` declares them (with a
``ParameterDescriptor`` carrying ``FloatingPointRange`` / ``IntegerRange`` so rclpy enforces the range too),
installs an on-set callback that rejects a bad value with a reason (rclpy then keeps the old value), and calls the
node back after a successful change so gains and setpoints take effect at run time.  Parameters that only make
sense at start (rates, seeds, mode) are declared read-only: ``--ros-args -p`` and params files still set them.

Array parameters (double arrays) get their element range checked by the callback, as rclpy checks ranges of
scalars only.  Values of a parameter file are overrides, so a key that the node does not declare is ignored by
rclpy; :func:`msbs_ros.launch.params_file.check_params_file` reports such keys (file, node, key) so a typo does not pass
silently, and :func:`~msbs_ros.launch.params_file.check_params_values` checks every value as the nodes it reaches
would, reading the file as rcl does.
"""
from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

from msbs_core.errors import ConfigError
from rcl_interfaces.msg import (
    FloatingPointRange,
    IntegerRange,
    ParameterDescriptor,
    SetParametersResult,
)
from rclpy.exceptions import InvalidParameterTypeException
from rclpy.node import Node
from rclpy.parameter import Parameter

Value = bool | int | float | str | list


@dataclass(frozen=True)
class ParamSpec:
    """One declared parameter.

    ``bounds``: inclusive (low, high) for a number or for every element of a double array; ``choices``: allowed
    strings; ``length``: required array length; ``runtime``: settable while running (else read-only);
    ``check``: extra validation, returns a reason string when the value is bad, else None.
    """

    name: str
    default: Value
    description: str
    units: str = ''
    bounds: tuple[float, float] | None = None
    choices: tuple[str, ...] | None = None
    length: int | None = None
    runtime: bool = False
    check: Callable[[Any], str | None] | None = field(default=None, compare=False)

    def descriptor(self) -> ParameterDescriptor:
        text = self.description + (f' [{self.units}]' if self.units else '')
        constraints = []
        d = ParameterDescriptor(description=text, read_only=not self.runtime)
        if self.bounds is not None:
            lo, hi = self.bounds
            if isinstance(self.default, bool):
                pass
            elif isinstance(self.default, int):
                d.integer_range = [IntegerRange(from_value=int(lo), to_value=int(hi), step=0)]
            elif isinstance(self.default, float):
                d.floating_point_range = [FloatingPointRange(from_value=float(lo), to_value=float(hi), step=0.0)]
            constraints.append(f'each value in [{lo}, {hi}]')
        if self.choices:
            constraints.append(f'one of {", ".join(self.choices)}')
        if self.length is not None:
            constraints.append(f'{self.length} values')
        d.additional_constraints = '; '.join(constraints)
        return d

    def validate(self, value: Any) -> str | None:
        """None if ``value`` is acceptable, else the reason it is not."""
        if value is None:  # rclpy declares an override of no type (an empty list in a params file) as None
            return f'{self.name}: has no value (an empty list?); expected {declared_type(self.default)}'
        if isinstance(self.default, list):
            values = list(value)
            if self.length is not None and len(values) != self.length:
                return f'{self.name}: {len(values)} values; expected {self.length}'
        else:
            values = [value]
        if self.choices is not None and value not in self.choices:
            return f'{self.name}: {value!r} is not one of {self.choices}'
        if isinstance(self.default, float) or (isinstance(self.default, list) and self.bounds is not None):
            for v in values:
                if not math.isfinite(float(v)):
                    return f'{self.name}: {v} is not finite'
        if self.bounds is not None and not isinstance(self.default, bool):
            lo, hi = self.bounds
            for v in values:
                if not lo <= v <= hi:
                    return f'{self.name}: {v} outside [{lo}, {hi}]{" " + self.units if self.units else ""}'
        if self.check is not None:
            return self.check(value)
        return None


class ParameterSet:
    """The declared parameters of one node, their validation and the run-time change hook.

    ``on_change(changed: dict[name, value])`` runs after rclpy stored a successful change; ``validate_all``
    (optional) sees the whole would-be parameter dict and returns a reason to reject (cross-parameter checks,
    e.g. gains that would destabilise the loop).
    """

    def __init__(self, node: Node, specs: Sequence[ParamSpec],
                 on_change: Callable[[dict[str, Any]], None] | None = None,
                 validate_all: Callable[[dict[str, Any]], str | None] | None = None) -> None:
        self.node = node
        self.specs = {s.name: s for s in specs}
        self._on_change = on_change
        self._validate_all = validate_all
        self.rejected = 0  #: count of rejected set requests (diagnostics)
        self.values: dict[str, Any] = {}
        for spec in specs:
            try:
                param = node.declare_parameter(spec.name, spec.default, spec.descriptor())
            except InvalidParameterTypeException as exc:
                quote = (f"; rcl reads -p VALUE as YAML, so a string of digits, true, null or 12e4 needs quotes: "
                         f"-p \"{spec.name}:='VALUE'\"") if isinstance(spec.default, str) else ''
                raise ConfigError(f'parameters of {node.get_fully_qualified_name()}', spec.name,
                                  f'rcl typed the given value otherwise ({str(exc).split(": ")[0]})',
                                  f'a {rcl_type(spec.default)}{quote}') from None
            self.values[spec.name] = _plain(param.value)
        bad = [r for r in (self.specs[n].validate(v) for n, v in self.values.items()) if r]
        if not bad and validate_all is not None:
            reason = validate_all(dict(self.values))
            bad = [reason] if reason else []
        if bad:
            msg = f'node {node.get_name()}: bad parameter value: {"; ".join(bad)}'
            raise ConfigError(f'parameters of {node.get_fully_qualified_name()}', bad[0].split(':')[0], msg)
        node.add_on_set_parameters_callback(self._on_set)
        node.add_post_set_parameters_callback(self._post_set)

    def __getitem__(self, name: str) -> Any:
        return self.values[name]

    def _on_set(self, params: list[Parameter]) -> SetParametersResult:
        proposed = dict(self.values)
        for p in params:
            spec = self.specs.get(p.name)
            if spec is None:
                continue  # rclpy's own (use_sim_time, ...)
            value = _plain(p.value)
            reason = spec.validate(value)
            if reason:
                return self._reject(reason)
            proposed[p.name] = value
        if self._validate_all is not None:
            reason = self._validate_all(proposed)
            if reason:
                return self._reject(reason)
        return SetParametersResult(successful=True)

    def _reject(self, reason: str) -> SetParametersResult:
        self.rejected += 1
        self.node.get_logger().warning(f'parameter change rejected (old value kept): {reason}')
        return SetParametersResult(successful=False, reason=reason)

    def _post_set(self, params: list[Parameter]) -> None:
        changed = {p.name: _plain(p.value) for p in params if p.name in self.specs}
        self.values.update(changed)
        if changed and self._on_change is not None:
            self._on_change(changed)


def _plain(value: Any) -> Any:
    """rclpy gives arrays as array.array / numpy; the specs compare against lists."""
    if isinstance(value, (bool, int, float, str)) or value is None:
        return value
    return [float(v) if isinstance(v, float) else v for v in value]


def rcl_type(value: Any) -> str:
    if isinstance(value, bool):
        return 'bool'
    if isinstance(value, int):
        return 'integer'
    if isinstance(value, float):
        return 'double'
    if isinstance(value, str):
        return 'string'
    if isinstance(value, list) and value:
        return rcl_type(value[0]) + ' array'
    return 'not set'


def declared_type(default: Any) -> str:
    return rcl_type(default) if not isinstance(default, list) else (rcl_type(default) if default else
                                                                       'double array')
