"""The one way the project reads a YAML file: bounded, strict, fast, and with one-line errors.

Every configuration file (rig file, run config, Table 3 file, ROS parameter files) goes through
:func:`load_yaml`, which refuses before or while parsing, each with a :class:`~msbs_core.errors.ConfigError`
naming the file:

- anything that is not a regular file, and files over ``max_bytes`` (1 MB for configs: the shipped ones are
  under 10 kB), read through a bounded read so ``/dev/zero`` or a growing file cannot exhaust memory;
- bytes that are not UTF-8 (a UTF-8 byte-order mark is accepted), with the offset of the first bad byte;
- aliases (``*name``, and so ``<<: *name`` merges): a billion-laughs file would expand exponentially, and
  rcl refuses them in parameter files too ("Will not support aliasing");
- nesting deeper than ``max_depth`` (checked on the event stream, before the recursive composer runs);
- the same key twice in one mapping, naming both lines (YAML says keys are unique; PyYAML keeps the last);
- more than one document, python/unknown tags (safe constructor only), and any other YAML error with its line.

Numbers such as ``1e-3`` are floats (as in YAML 1.2 and rcl), not the strings YAML 1.1 makes of them.

The C parser of libyaml is used through PyYAML when it is built in (``yaml.__with_libyaml__``): a 1 MB rig file
loads in tens of milliseconds instead of seconds (``python test/bench/bench_yaml.py``).  :func:`preview` turns a
bad value into a short, bounded text for an error message (never the whole value).
"""
from __future__ import annotations

import os
import re
import reprlib
import stat
from pathlib import Path
from typing import Any

import yaml

from msbs_core.errors import ConfigError

MAX_CONFIG_BYTES = 1_000_000  #: size limit of a configuration file
MAX_DEPTH = 32  #: nesting limit of mappings and sequences (the shipped files nest 4 deep)

#: libyaml's C parser when PyYAML was built with it, else the pure-Python one (same results, slower)
_BASE = getattr(yaml, 'CSafeLoader', yaml.SafeLoader)
C_PARSER = _BASE is not yaml.SafeLoader


class _Loader(_BASE):  # type: ignore[misc, valid-type]
    """Safe loader that also reads ``1e-3`` and ``2E6`` as floats (YAML 1.2; YAML 1.1 makes them strings)."""


_Loader.add_implicit_resolver('tag:yaml.org,2002:float', re.compile(r'^[-+]?(?:[0-9]+(?:\.[0-9]*)?|\.[0-9]+)'
                                                                     r'[eE][-+]?[0-9]+$'), list('-+0123456789.'))
_LOADER = _Loader

_REPR = reprlib.Repr()
_REPR.maxlevel, _REPR.maxlist, _REPR.maxtuple, _REPR.maxdict = 2, 4, 4, 4
_REPR.maxset, _REPR.maxstring, _REPR.maxother, _REPR.maxlong = 4, 40, 40, 40


def preview(value: Any, limit: int = 60) -> str:
    """A short repr of ``value`` for an error message: at most ``limit`` characters, never the whole value."""
    if isinstance(value, int) and not isinstance(value, bool) and value.bit_length() > 64:
        return f'<integer of {value.bit_length()} bits>'  # repr() of a huge int is slow or refused
    text = _REPR.repr(value)
    return text if len(text) <= limit else text[:limit - 3] + '...'


def describe(value: Any, limit: int = 60) -> str:
    """'null', 'a list [...]', 'a mapping {...}' or the short repr of a scalar, for 'got ...' in a message."""
    if value is None:
        return 'null'
    if isinstance(value, dict):
        return f'a mapping {preview(value, limit)}'
    if isinstance(value, list):
        return f'a list {preview(value, limit)}'
    return preview(value, limit)


def read_text(path: Path | str, what: str = 'file', max_bytes: int = MAX_CONFIG_BYTES) -> str:
    """The text of a regular file of at most ``max_bytes`` bytes of UTF-8; ConfigError naming the file otherwise."""
    p = Path(path)
    try:
        st = os.stat(p)
    except FileNotFoundError:
        raise ConfigError(p, '', 'no such file', f'a {what}') from None
    except OSError as exc:
        raise ConfigError(p, '', f'cannot read ({exc.strerror or exc})', f'a readable {what}') from None
    if not stat.S_ISREG(st.st_mode):
        kind = 'a directory' if stat.S_ISDIR(st.st_mode) else 'not a regular file'
        raise ConfigError(p, '', f'is {kind}', f'a {what}')
    if st.st_size > max_bytes:
        raise ConfigError(p, '', f'is {st.st_size} bytes', f'a {what} of at most {max_bytes} bytes')
    try:
        with open(p, 'rb') as f:
            data = f.read(max_bytes + 1)
    except OSError as exc:
        raise ConfigError(p, '', f'cannot read ({exc.strerror or exc})', f'a readable {what}') from None
    if len(data) > max_bytes:
        raise ConfigError(p, '', f'is more than {max_bytes} bytes', f'a {what} of at most {max_bytes} bytes')
    try:
        return data.decode('utf-8-sig')
    except UnicodeDecodeError as exc:
        raise ConfigError(p, '', f'is not UTF-8 text (byte 0x{data[exc.start]:02x} at offset {exc.start})',
                          f'a {what} in UTF-8') from None


def _one_line(text: Any, limit: int = 100) -> str:
    flat = ' '.join(str(text).split())
    return flat if len(flat) <= limit else flat[:limit - 3] + '...'


def _line(mark: Any) -> str:
    return f'line {mark.line + 1}' if mark is not None else 'unknown line'


def _check_events(text: str, path: Path, max_depth: int) -> None:
    """Aliases and nesting depth, on the event stream (no recursion, no expansion)."""
    depth = 0
    for event in yaml.parse(text, Loader=_LOADER):
        if isinstance(event, (yaml.MappingStartEvent, yaml.SequenceStartEvent)):
            depth += 1
            if depth > max_depth:
                raise ConfigError(path, '', f'nested more than {max_depth} levels deep at {_line(event.start_mark)}',
                                  f'at most {max_depth} levels')
        elif isinstance(event, (yaml.MappingEndEvent, yaml.SequenceEndEvent)):
            depth -= 1
        elif isinstance(event, yaml.AliasEvent):
            raise ConfigError(path, '', f'YAML alias *{preview(event.anchor, 30)} at {_line(event.start_mark)}',
                              'values written out (aliases and merge keys are not accepted)')


def _key_text(node: yaml.Node) -> str:
    if not isinstance(node, yaml.ScalarNode):
        return f'<{node.id} key>'
    return node.value if len(node.value) <= 40 else node.value[:37] + '...'


def _check_duplicates(node: yaml.Node, path: Path, where: str = '') -> None:
    """The same key twice in one mapping (scalar keys compared by tag and text, as YAML defines equality)."""
    stack = [(node, where)]
    while stack:
        n, at = stack.pop()
        if isinstance(n, yaml.MappingNode):
            seen: dict[tuple[str, str], Any] = {}
            for k, v in n.value:
                name = _key_text(k)
                dotted = f'{at}.{name}' if at else name
                if isinstance(k, yaml.ScalarNode):
                    ident = (k.tag, k.value)
                    if ident in seen:
                        raise ConfigError(path, dotted, f'appears twice ({_line(seen[ident])} and '
                                          f'{_line(k.start_mark)})', 'each key once per mapping')
                    seen[ident] = k.start_mark
                stack.append((v, dotted))
        elif isinstance(n, yaml.SequenceNode):
            stack.extend((v, f'{at}[{i}]') for i, v in enumerate(n.value))


def compose_yaml(text: str, path: Path | str = '<yaml>', max_depth: int = MAX_DEPTH) -> yaml.Node | None:
    """The checked node tree of ``text`` (None for an empty document); ConfigError on every refusal above."""
    p = Path(path)
    try:
        _check_events(text, p, max_depth)
        loader = _LOADER(text)
        try:
            node = loader.get_single_node()
        finally:
            loader.dispose()
    except yaml.MarkedYAMLError as exc:
        mark = exc.problem_mark or exc.context_mark
        raise ConfigError(p, '', f'not valid YAML at {_line(mark)}: {_one_line(exc.problem or exc.context)}') from None
    except yaml.YAMLError as exc:
        raise ConfigError(p, '', f'not valid YAML ({_one_line(exc)})') from None
    if node is not None:
        _check_duplicates(node, p)
    return node


def construct(node: yaml.Node | None, path: Path | str = '<yaml>') -> Any:
    """Plain Python values (dict, list, str, int, float, bool, None, ...) of a checked node tree."""
    if node is None:
        return None
    loader = _LOADER('')
    try:
        return loader.construct_document(node)
    except yaml.MarkedYAMLError as exc:
        raise ConfigError(path, '', f'not valid YAML at {_line(exc.problem_mark)}: {_one_line(exc.problem)}') from None
    except (yaml.YAMLError, ValueError, TypeError, OverflowError) as exc:
        # e.g. an integer of more than 4300 digits (ValueError), an unhashable key (ConstructorError)
        raise ConfigError(path, '', f'not valid YAML ({_one_line(exc)})') from None
    finally:
        loader.dispose()


def load_yaml(path: Path | str, what: str = 'YAML file', max_bytes: int = MAX_CONFIG_BYTES,
              max_depth: int = MAX_DEPTH) -> Any:
    """Read, check and parse one YAML file (see the module docstring); None for an empty file."""
    p = Path(path)
    text = read_text(p, what, max_bytes)
    return construct(compose_yaml(text, p, max_depth), p)


def parse_yaml(text: str, source: str = '<yaml>', max_depth: int = MAX_DEPTH) -> Any:
    """:func:`load_yaml` for text already in memory."""
    if len(text) > MAX_CONFIG_BYTES:
        raise ConfigError(source, '', f'is {len(text)} characters', f'at most {MAX_CONFIG_BYTES}')
    return construct(compose_yaml(text, source, max_depth), source)
