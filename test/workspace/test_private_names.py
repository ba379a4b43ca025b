"""No module of src/ reads or writes another module's leading-underscore name (the components' contract rule).

A name ``_x`` is a module's own when that module defines it: a function, class, argument, local or module
variable, or an attribute assigned on ``self``/``cls``.  ``obj._x`` (read or write) and ``from m import _x``
of a name the module does not define are reported, as are stdlib privates (``sys._getframe``).  namedtuple's
public ``_replace``/``_asdict``/``_fields``/``_make`` are allowed.
"""
from __future__ import annotations

import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
SRC = ROOT / 'src'
PUBLIC_UNDERSCORE = {'_replace', '_asdict', '_fields', '_make'}


def _private(name: str) -> bool:
    return name.startswith('_') and not (name.startswith('__') and name.endswith('__'))


def _own_names(tree: ast.AST) -> set[str]:
    own: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)):
            own.add(node.name)
        elif isinstance(node, ast.Name) and isinstance(node.ctx, ast.Store):
            own.add(node.id)
        elif isinstance(node, ast.arg):
            own.add(node.arg)
        elif isinstance(node, ast.alias):
            own.add(node.asname or node.name.split('.')[0])
        elif (isinstance(node, ast.Attribute) and isinstance(node.ctx, ast.Store)
              and isinstance(node.value, ast.Name) and node.value.id in ('self', 'cls')):
            own.add(node.attr)
    return {n for n in own if _private(n)}


def crossings(path: Path) -> list[str]:
    """``file:line: name`` for every use of another module's leading-underscore name in ``path``."""
    tree = ast.parse(path.read_text(), str(path))
    own = _own_names(tree)
    found = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Attribute) and _private(node.attr):
            if node.attr not in own and node.attr not in PUBLIC_UNDERSCORE:
                found.append(f'{path.relative_to(SRC)}:{node.lineno}: .{node.attr}')
        elif isinstance(node, ast.ImportFrom):
            found += [f'{path.relative_to(SRC)}:{node.lineno}: import {a.name}' for a in node.names
                      if _private(a.name)]
    return found


def _modules(package: str) -> list[Path]:
    return sorted(p for p in (SRC / package).rglob('*.py') if 'egg-info' not in str(p))


def test_checker_finds_a_crossing(tmp_path):
    bad = SRC / 'msbs_core' / '_probe_private.py'
    try:
        bad.write_text('from os import _exit\n\n\ndef f(plant):\n    plant._x = 1\n    return plant.t\n')
        assert [c.split(': ', 1)[1] for c in crossings(bad)] == ['import _exit', '._x']
    finally:
        bad.unlink()


def test_core_uses_only_public_names_of_other_modules():
    found = [c for p in _modules('msbs_core') for c in crossings(p)]
    assert not found, '\n'.join(found)


def test_ros_uses_only_public_names_of_other_modules():
    found = [c for p in _modules('msbs_ros') for c in crossings(p)]
    assert not found, '\n'.join(found)
