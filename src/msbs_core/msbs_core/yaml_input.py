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

Values are built straight from the event stream of libyaml's C parser (through PyYAML, when it is built in),
each distinct scalar resolved once; what only PyYAML's composer handles (explicit tags, merge keys, complex keys)
falls back to it, with the same result (load times: ``test/bench/bench_badinput.py``).  :func:`preview` and
:func:`describe` turn a bad value into a short, bounded text for an error message (never the whole value).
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


class _Fallback(Exception):
    """A construct the event-stream reader leaves to PyYAML's composer (explicit tags, complex keys, merges)."""


_PLAIN_TAGS = {None, '!', 'tag:yaml.org,2002:str', 'tag:yaml.org,2002:int', 'tag:yaml.org,2002:float',
               'tag:yaml.org,2002:bool', 'tag:yaml.org,2002:null'}
_MERGE = 'tag:yaml.org,2002:merge'


def _read_events(text: str, path: Path, max_depth: int) -> Any:
    """Plain values straight from libyaml's event stream, with every check of :func:`compose_yaml`.

    The same values PyYAML's safe loader constructs, several times faster on a large file: no node tree, and each
    distinct scalar text resolved and constructed once.  Raises _Fallback for what only the composer handles.
    """
    resolver = _Loader('')
    constructor = resolver
    parser = _Loader(text)
    next_event = parser.get_event
    cache: dict[tuple[str, bool, bool], Any] = {}
    root: list[Any] = []
    stack: list[tuple[Any, Any, int]] = []  # (container, pending key or _NO_KEY, depth)
    keys: list[dict[Any, int]] = []
    docs = 0
    try:
        while True:
            event = next_event()
            kind = type(event)
            if kind is yaml.StreamEndEvent or event is None:
                break
            if kind is yaml.ScalarEvent:
                if event.tag not in _PLAIN_TAGS:
                    raise _Fallback()
                plain = event.implicit[0] and event.tag is None
                ident = (event.value, plain, event.implicit[1])
                if ident in cache:
                    value = cache[ident]
                else:
                    tag = event.tag if event.tag not in (None, '!') else resolver.resolve(
                        yaml.ScalarNode, event.value, event.implicit)
                    if tag == _MERGE:
                        raise _Fallback()
                    value = constructor.construct_object(yaml.ScalarNode(tag, event.value, event.start_mark,
                                                                         event.end_mark, event.style))
                    cache[ident] = value
                value_event = event
            elif kind is yaml.MappingStartEvent or kind is yaml.SequenceStartEvent:
                if event.tag not in (None, '!', 'tag:yaml.org,2002:map', 'tag:yaml.org,2002:seq'):
                    raise _Fallback()
                if len(stack) >= max_depth:
                    raise ConfigError(path, '', f'nested more than {max_depth} levels deep at '
                                      f'{_line(event.start_mark)}', f'at most {max_depth} levels')
                if stack and isinstance(stack[-1][0], dict) and stack[-1][1] is _NO_KEY:
                    raise _Fallback()  # a mapping or list as a key
                container: Any = {} if kind is yaml.MappingStartEvent else []
                stack.append((container, _NO_KEY, event.start_mark.line))
                if kind is yaml.MappingStartEvent:
                    keys.append({})
                continue
            elif kind is yaml.MappingEndEvent or kind is yaml.SequenceEndEvent:
                value, _, _ = stack.pop()
                if kind is yaml.MappingEndEvent:
                    keys.pop()
                value_event = None
            elif kind is yaml.AliasEvent:
                raise ConfigError(path, '', f'YAML alias *{preview(event.anchor, 30)} at {_line(event.start_mark)}',
                                  'values written out (aliases and merge keys are not accepted)')
            elif kind is yaml.DocumentStartEvent:
                docs += 1
                if docs > 1:
                    raise ConfigError(path, '', f'not valid YAML at {_line(event.start_mark)}: more than one '
                                      'document', 'one YAML document')
                continue
            else:
                continue
            if not stack:
                root.append(value)
                continue
            container, pending, _ = stack[-1]
            if isinstance(container, list):
                container.append(value)
            elif pending is _NO_KEY:
                try:
                    hash(value)
                except TypeError:
                    raise _Fallback() from None
                stack[-1] = (container, value, 0)
                seen = keys[-1]
                line = value_event.start_mark.line if value_event is not None else 0
                if value in seen:
                    name = value if isinstance(value, str) else preview(value, 40)
                    raise ConfigError(path, _dotted(stack, name), f'appears twice (line {seen[value] + 1} and '
                                      f'line {line + 1})', 'each key once per mapping')
                seen[value] = line
            else:
                container[pending] = value
                stack[-1] = (container, _NO_KEY, 0)
    except yaml.MarkedYAMLError as exc:
        where = _line(exc.problem_mark or exc.context_mark)
        raise ConfigError(path, '', f'not valid YAML at {where}: {_one_line(exc.problem or exc.context)}') from None
    except yaml.YAMLError as exc:
        raise ConfigError(path, '', f'not valid YAML ({_one_line(exc)})') from None
    except (ValueError, TypeError, OverflowError) as exc:
        raise ConfigError(path, '', f'not valid YAML ({_one_line(exc)})') from None
    finally:
        resolver.dispose()
        parser.dispose()
    return root[0] if root else None


_NO_KEY = object()


def _dotted(stack: list, last: str) -> str:
    parts = []
    for container, pending, _ in stack[:-1]:
        if isinstance(container, dict) and pending is not _NO_KEY:
            parts.append(pending if isinstance(pending, str) else preview(pending, 40))
        elif isinstance(container, list):
            parts[-1:] = [f'{parts[-1] if parts else ""}[{len(container)}]']
    parts.append(last)
    return '.'.join(str(p) for p in parts)


def _parse(text: str, path: Path, max_depth: int) -> Any:
    try:
        return _read_events(text, path, max_depth)
    except _Fallback:
        return construct(compose_yaml(text, path, max_depth), path)


def load_yaml(path: Path | str, what: str = 'YAML file', max_bytes: int = MAX_CONFIG_BYTES,
              max_depth: int = MAX_DEPTH) -> Any:
    """Read, check and parse one YAML file (see the module docstring); None for an empty file."""
    p = Path(path)
    return _parse(read_text(p, what, max_bytes), p, max_depth)


def parse_yaml(text: str, source: str = '<yaml>', max_depth: int = MAX_DEPTH) -> Any:
    """:func:`load_yaml` for text already in memory."""
    if len(text) > MAX_CONFIG_BYTES:
        raise ConfigError(source, '', f'is {len(text)} characters', f'at most {MAX_CONFIG_BYTES}')
    return _parse(text, Path(source), max_depth)
