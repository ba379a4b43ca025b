r"""The launcher's pre-check of ROS parameter files and ``-p`` overrides, reading them as rcl does.

rcl reads a parameter file itself (rcl_yaml_param_parser) and rclpy applies a section to a node when the section's
name, with '/*' turned into the regex '(/\w+)' ('/**' into '(/\w+)*'), matches the node's fully qualified name
(rclpy/src/rclpy/node.cpp, _populate_node_parameters_from_rcl_params).  The pre-check below asks rcl itself
whether it accepts the file (rclpy.init on a throwaway context: aliases, mixed lists, empty values, bad node
names), then reads it the way rcl does (nested keys join into the node name with '/' up to ros__parameters,
nested parameter keys join with '.', scalars typed as rcl's get_value types them) and checks every value against
the ParamSpecs of the nodes it reaches, as rclpy's declare_parameter and ParameterSet would.
"""
from __future__ import annotations

import difflib
import math
import re
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from msbs_core.errors import ConfigError
from msbs_core.yaml_input import preview

from msbs_ros.params import ParamSpec, declared_type, rcl_type

PARAMS_KEY = 'ros__parameters'

_RCL_TRUE = {'Y', 'y', 'yes', 'Yes', 'YES', 'true', 'True', 'TRUE', 'on', 'On', 'ON'}
_RCL_FALSE = {'N', 'n', 'no', 'No', 'NO', 'false', 'False', 'FALSE', 'off', 'Off', 'OFF'}
_RCL_SPECIAL = {'.nan': math.nan, '.NaN': math.nan, '.NAN': math.nan, '.inf': math.inf, '.Inf': math.inf,
                '.INF': math.inf, '+.inf': math.inf, '+.Inf': math.inf, '+.INF': math.inf, '-.inf': -math.inf,
                '-.Inf': -math.inf, '-.INF': -math.inf}
_STRTOL = re.compile(r'\s*([+-]?)(0[xX][0-9a-fA-F]+|0[0-7]*|[1-9][0-9]*)')
_STRTOD_DEC = re.compile(r'\s*[+-]?(?:[0-9]+\.?[0-9]*|\.[0-9]+)(?:[eE][+-]?[0-9]+)?')
_STRTOD_HEX = re.compile(r'\s*[+-]?0[xX](?:[0-9a-fA-F]+\.?[0-9a-fA-F]*|\.[0-9a-fA-F]+)(?:[pP][+-]?[0-9]+)?')
_STRTOD_WORD = re.compile(r'\s*[+-]?(?:inf(?:inity)?|nan(?:\([0-9A-Za-z_]*\))?)', re.IGNORECASE)
_INT64 = (-2**63, 2**63 - 1)
_NODE_KEY = re.compile(r'/?(?:(?:\*\*|\*|[A-Za-z_][A-Za-z0-9_]*)/)*(?:\*\*|\*|[A-Za-z_][A-Za-z0-9_]*)/?')


def rcl_scalar(text: str, quoted: bool) -> bool | int | float | str:
    """The value rcl gives a YAML scalar (rcl_yaml_param_parser get_value): bool, int64, double or string."""
    if quoted:
        return text
    if text in _RCL_TRUE:
        return True
    if text in _RCL_FALSE:
        return False
    m = _STRTOL.fullmatch(text)
    if m:
        digits = m.group(2)
        base = 16 if digits[:2].lower() == '0x' else 8 if digits.startswith('0') and len(digits) > 1 else 10
        value = int(digits, base) * (-1 if m.group(1) == '-' else 1)
        if _INT64[0] <= value <= _INT64[1]:
            return value
        # strtol overflow (ERANGE): rcl goes on to strtod
    if text in _RCL_SPECIAL:
        return _RCL_SPECIAL[text]
    value = None
    if _STRTOD_HEX.fullmatch(text):
        body = text.strip()
        value = float.fromhex(body if 'p' in body.lower() else body + 'p0')
    elif _STRTOD_DEC.fullmatch(text) or _STRTOD_WORD.fullmatch(text):
        value = float(text.strip().lower().split('(')[0].replace('infinity', 'inf'))
    if value is not None:
        overflow = math.isinf(value) and not _STRTOD_WORD.fullmatch(text)
        underflow = abs(value) < 2.2250738585072014e-308 and any(c in '123456789' for c in
                                                                 text.lower().split('e')[0].split('p')[0])
        if not (overflow or underflow):  # strtod's ERANGE: rcl keeps the text as a string
            return value
    return text


@dataclass
class ParamsSection:
    """One ``<node name>: ros__parameters:`` section as rcl reads it."""

    name: str  #: the node name as written, nested keys joined with '/' (e.g. '/**', 'ns/plant')
    line: int
    values: dict[str, Any] = field(default_factory=dict)  #: dotted parameter name -> rcl-typed value
    lines: dict[str, int] = field(default_factory=dict)

    def pattern(self) -> re.Pattern:
        name = self.name if self.name.startswith('/') else '/' + self.name
        return re.compile(name.replace('/*', r'(/\w+)'))

    def matches(self, fqn: str) -> bool:
        return self.pattern().fullmatch(fqn) is not None


def rcl_refusal(path: Path) -> str | None:
    """rcl's own reason to refuse the parameter file (None if it accepts it): rclpy.init on a throwaway context."""
    import os

    import rclpy
    from rclpy.context import Context
    from rclpy.signals import SignalHandlerOptions

    ctx = Context()
    saved = os.dup(2)
    try:
        with open(os.devnull, 'w') as null:
            os.dup2(null.fileno(), 2)  # rcl logs "Failed to parse global arguments" on stderr; we report it
            try:
                rclpy.init(args=['msbs-params-check', '--ros-args', '--params-file', str(path)], context=ctx,
                           signal_handler_options=SignalHandlerOptions.NO)  # the caller's signals stay its own
            except Exception as exc:  # RCLError and friends from the C extension
                text = str(exc)
                m = re.search(r'Error: (.*?)(?:, at /|$)', text, re.S)
                return ' '.join((m.group(1) if m else text).split())[:200]
            finally:
                os.dup2(saved, 2)
    finally:
        os.close(saved)
    ctx.try_shutdown()
    return None


#: what a ROS parameter file holds, for its errors
PARAMS_FILE_SHAPE = 'node_name: ros__parameters: {name: value}'


def read_params_file(path: str | Path) -> list[ParamsSection]:
    """The sections of a ROS parameter file as rcl reads them; ConfigError (file, key, reason) when rcl, or the
    project's YAML rules (size, duplicate keys, depth), refuse it."""
    import yaml
    from msbs_core.yaml_input import compose_yaml, read_text

    path = Path(path)
    text = read_text(path, f'ROS parameter file ({PARAMS_FILE_SHAPE})')
    root = compose_yaml(text, path)
    if not isinstance(root, yaml.MappingNode):
        raise ConfigError(path, '', f'is {"empty" if root is None else "not a mapping"}', PARAMS_FILE_SHAPE)
    refusal = rcl_refusal(path)
    if refusal:
        raise ConfigError(path, '', f'rcl refuses it: {refusal}', PARAMS_FILE_SHAPE)
    reader = _ParamsFileReader(path)
    reader.nodes(root, '')
    return reader.sections


class _ParamsFileReader:
    """The walk over a parameter file's YAML nodes: node names and namespaces down to each ``ros__parameters``
    section, then its (nested) parameters, each value typed as rcl types it."""

    def __init__(self, path: Path) -> None:
        self.path = path
        self.sections: list[ParamsSection] = []

    def fail(self, key: str, node: Any, problem: str, want: str = PARAMS_FILE_SHAPE) -> ConfigError:
        return ConfigError(self.path, key, f'{problem} (line {node.start_mark.line + 1})', want)

    def params(self, sec: ParamsSection, mapping: Any, prefix: str) -> None:
        import yaml

        if not isinstance(mapping, yaml.MappingNode):
            raise self.fail(f'{sec.name}.{prefix or PARAMS_KEY}', mapping, 'is not a mapping', 'name: value entries')
        for k, v in mapping.value:
            name = f'{prefix}.{k.value}' if prefix else str(k.value)
            if isinstance(v, yaml.MappingNode):
                self.params(sec, v, name)
                continue
            if isinstance(v, yaml.SequenceNode):
                if not v.value:
                    raise self.fail(f'{sec.name}: {name}', v, 'is an empty list, which rcl gives no type (the node '
                                    'would get no value)', 'a list of at least one value')
                if not all(isinstance(x, yaml.ScalarNode) for x in v.value):
                    raise self.fail(f'{sec.name}: {name}', v, 'is a list holding lists or mappings', 'a flat list')
                value: Any = [rcl_scalar(x.value, x.style in ("'", '"')) for x in v.value]
            else:
                value = rcl_scalar(v.value, v.style in ("'", '"'))
            sec.values[name] = value
            sec.lines[name] = v.start_mark.line + 1

    def nodes(self, mapping: Any, prefix: str) -> None:
        import yaml

        keys = [k.value for k, _ in mapping.value if isinstance(k, yaml.ScalarNode)]
        if PARAMS_KEY in keys and len(keys) > 1:
            others = ', '.join(str(k) for k in keys if k != PARAMS_KEY)[:60]
            raise self.fail(prefix, mapping, f'holds {PARAMS_KEY} beside other keys ({others}); rcl then reads the '
                            'nested node names without this namespace', 'a node name or namespace holding either '
                            f'{PARAMS_KEY} or more names')
        for k, v in mapping.value:
            key = str(k.value)
            if key == PARAMS_KEY:
                sec = ParamsSection(prefix, k.start_mark.line + 1)
                self.params(sec, v, '')
                self.sections.append(sec)
                continue
            if key.startswith(PARAMS_KEY):
                raise self.fail(f'{prefix}/{key}'.lstrip('/'), k, f'{key[:40]!r} is not {PARAMS_KEY}')
            name = key if not prefix else prefix + ('' if prefix.endswith('/') else '/') + key
            if not _NODE_KEY.fullmatch(key):
                raise self.fail(name[:80], k, 'is not a node name, namespace or wildcard',
                                'names of letters, digits and _, joined by /, or * and **')
            if not isinstance(v, yaml.MappingNode):
                raise self.fail(name[:80], v, f'has no {PARAMS_KEY} section')
            self.nodes(v, name)


def _graph_fqns(nodes: Iterable[str], namespace: str) -> dict[str, str]:
    ns = '/' + namespace.strip('/') if namespace.strip('/') else ''
    return {f'{ns}/{n}': n for n in nodes}


def check_params_file(path: str | Path, declared: dict[str, Iterable[str]], namespace: str = '') -> list[str]:
    """Sections and keys of a ROS parameter file that reach no declared parameter: ['<file>: <node>: <key>: ...'].

    ``declared`` maps node name -> declared parameter names (rclpy's own ``use_sim_time`` is always allowed); the
    nodes run in ``namespace``.  A section (``/**``, ``/**/node``, ``/ns/node``, nested namespaces, as rcl reads
    them) that matches no node, or a key that no node it matches declares, is a problem.  Raises ConfigError when
    the file is not a parameter file rcl accepts.
    """
    path = Path(path)
    fqns = _graph_fqns(declared, namespace)
    problems = []
    for sec in read_params_file(path):
        targets = [n for fqn, n in fqns.items() if sec.matches(fqn)]
        if not targets:
            problems.append(f'{path}: {sec.name}: matches no node of the graph (nodes: {", ".join(fqns)})')
            continue
        allowed = set().union(*(set(declared[t]) for t in targets)) | {'use_sim_time'}
        for key in sec.values:
            if key not in allowed:
                near = difflib.get_close_matches(key, sorted(allowed), n=1)
                hint = f' (did you mean {near[0]!r}?)' if near else ''
                problems.append(f'{path}: {sec.name}: {key}: not a parameter of {", ".join(targets)}{hint}')
    return problems


_USE_SIM_TIME = ParamSpec('use_sim_time', False, 'rclpy: follow /clock')


def check_params_values(path: str | Path, specs: dict[str, Sequence[ParamSpec]], namespace: str = '') -> list[str]:
    """Values of a ROS parameter file that a node would refuse: ['<file>: <node>: <key>: <reason>'].

    Each section is applied to every node whose name it matches (``/**`` to all); a value is checked as rclpy
    declares it (the rcl type must be the declared type: an integer for a double parameter is refused, as rclpy
    raises InvalidParameterTypeException) and then as the node's ParameterSet does (range, length, choices, the
    spec's own check), so nothing that passes can stop a node at start.
    """
    path = Path(path)
    fqns = _graph_fqns(specs, namespace)
    problems = []
    for sec in read_params_file(path):
        for fqn, target in fqns.items():
            if not sec.matches(fqn):
                continue
            by_name = {s.name: s for s in (*specs[target], _USE_SIM_TIME)}
            for key, value in sec.values.items():
                spec = by_name.get(key)
                if spec is None:
                    continue
                reason = _type_problem(spec, value) or spec.validate(value)
                if reason:
                    where = f'{sec.name} ({target})' if sec.name.lstrip('/') != target else target
                    problems.append(f'{path}: {where}: {key}: {reason.removeprefix(key + ": ")} '
                                    f'(line {sec.lines[key]})')
    return problems


def rcl_arg_value(text: str) -> Any:
    """The value rcl gives ``-p name:=TEXT`` (rcl_parse_yaml_value: one YAML scalar or a flow sequence of
    scalars, typed as in a parameter file); None if rcl would not read it as either."""
    import yaml

    try:
        node = yaml.compose(text, Loader=yaml.CSafeLoader if hasattr(yaml, 'CSafeLoader') else yaml.SafeLoader)
    except yaml.YAMLError:
        return None
    if node is None:
        return ''
    if isinstance(node, yaml.ScalarNode):
        return rcl_scalar(node.value, node.style in ("'", '"'))
    if isinstance(node, yaml.SequenceNode) and all(isinstance(x, yaml.ScalarNode) for x in node.value):
        return [rcl_scalar(x.value, x.style in ("'", '"')) for x in node.value]
    return None


def check_params_args(pairs: Sequence[str], specs: Sequence[ParamSpec]) -> list[str]:
    """``-p name:=value`` texts a node with ``specs`` would refuse: ['-p NAME:=VALUE: <reason>']."""
    by_name = {s.name: s for s in (*specs, _USE_SIM_TIME)}
    problems = []
    for pair in pairs:
        key, _, text = pair.partition(':=')
        spec = by_name.get(key)
        value = rcl_arg_value(text)
        if spec is None or value is None:
            continue
        reason = _type_problem(spec, value) or spec.validate(value)
        if reason:
            if isinstance(spec.default, str) and not isinstance(value, str):
                reason += (f" (rcl reads -p VALUE as YAML: a string of digits, true, null or 12e4 needs quotes, "
                           f"-p \"{key}:='{text}'\")")
            problems.append(f'-p {preview(pair)}: {reason.removeprefix(key + ": ")}')
    return problems


def _type_problem(spec: ParamSpec, value: Any) -> str | None:
    want, got = declared_type(spec.default), rcl_type(value)
    if want == got:
        return None
    shown = preview(value)
    if want in ('double', 'double array') and got in ('integer', 'integer array'):
        return (f'{shown} is read by rcl as {got}, {spec.name} is declared {want} and rclpy does not convert '
                f'(write {"40.0" if want == "double" else "[1.0, 2.0]"}-style numbers with a decimal point)')
    return f'{shown} is read by rcl as {got}; expected {want}'
