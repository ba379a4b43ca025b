"""Design keys: ``rig.<path>`` names a value of the rig file, any other dotted key one of the run configuration.

Rig paths follow the file's nesting; a list takes a selection ``[i]``, ``[a:b]`` (Python slice) or ``[*]``, and
a vector an element ``center[2]``.  Two derived keys move the selected coils or magnets relative to the file:
``radial_offset`` (m, outward from the rig's z axis in the xy plane) and ``z_offset`` (m, away from the z = 0
plane).  Examples::

    rig.electromagnets.coils[0:4].radial_offset      the upper coils, outward
    rig.electromagnets.turns                         every coil's turns (the group value)
    rig.electromagnets.coils[*].turns                each coil's own turns (tolerances: one draw per coil)
    rig.permanent_magnets[*].z_offset                the magnet gap (grows by twice the value)
    rig.model.magnets[*].remanence                   magnet strength
    control.bandwidth_hz                             a run-configuration key

A selected item without its own value of a group key (``turns``, ``radius``, ``max_current``, ...) starts from
the group's.  Values are SI numbers.
"""
from __future__ import annotations

import copy
import re
from pathlib import Path
from typing import Any

import numpy as np

from msbs_core.errors import InputError
from msbs_core.rig.rig_file import parse_rig
from msbs_core.yaml_input import load_yaml

PART = re.compile(r'^([A-Za-z_][A-Za-z0-9_]*)(?:\[([^\]]+)\])?$')
_INTEGER_LEAVES = {'turns', 'stacked_layers'}
_DERIVED = {'radial_offset', 'z_offset'}


def is_rig_key(key: str) -> bool:
    return key.startswith('rig.')


def select(items: list, sel: str, key: str) -> list[int]:
    n = len(items)
    if sel == '*':
        return list(range(n))
    try:
        if ':' in sel:
            a, b = (int(v) if v else None for v in sel.split(':', 1))
            idx = list(range(n))[slice(a, b)]
        else:
            i = int(sel)
            if not -n <= i < n:
                raise ValueError
            idx = [i % n]
    except ValueError:
        raise InputError(f'design key {key}: [{sel}] does not select from the {n} entries; expected an index, '
                         'a slice a:b or *') from None
    if not idx:
        raise InputError(f'design key {key}: [{sel}] selects none of the {n} entries')
    return idx


def _si_positions(doc: dict, path: str) -> dict:
    """The rig document with every centre written as SI numbers (the parsed file's), so offsets can add to them."""
    spec = parse_rig(doc, path)
    out = copy.deepcopy(doc)
    rig = out['rig']
    em = rig['electromagnets']
    for item, c in zip(em['coils'], spec.coils, strict=True):
        item['center'] = [float(v) for v in c.center]
        for k in ('radius', 'turns', 'max_current'):
            if k in item:
                item[k] = getattr(c, k)
            elif k in em:  # the group value, in SI (every coil without its own has it)
                em[k] = getattr(c, k)
    for item, m in [*zip(rig.get('permanent_magnets') or [], spec.magnets, strict=True),
                    *zip(rig['model']['magnets'], spec.model_magnets, strict=True)]:
        item['center'] = [float(v) for v in m.center]
        for k in ('outer_diameter', 'inner_diameter', 'thickness', 'remanence'):
            if k in item:
                item[k] = float(getattr(m, k))
    rig['model']['mass'] = float(spec.mass)
    rig['model']['inertia'] = [float(v) for v in np.diag(spec.inertia)]
    return out


def load_rig_doc(path: str | Path) -> dict:
    """The rig file as a document with SI centres (checked once here: a bad file fails before any design)."""
    doc = load_yaml(Path(path), 'rig YAML file (e.g. config/paper_rig.yaml)')
    return _si_positions(doc, str(path))


def _set_leaf(node: dict, leaf: str, index: int | None, value: float, key: str, group: dict | None,
              add: bool) -> None:
    if leaf in _DERIVED:
        c = node.get('center')
        if not isinstance(c, list) or len(c) != 3:
            raise InputError(f'design key {key}: {leaf} needs an item with a center')
        if leaf == 'z_offset':
            c[2] = c[2] + (value if c[2] >= 0 else -value)
        else:
            r = (c[0] ** 2 + c[1] ** 2) ** 0.5
            if r == 0.0:
                raise InputError(f'design key {key}: an item on the z axis has no radial direction')
            c[0], c[1] = c[0] * (1 + value / r), c[1] * (1 + value / r)
        return
    base = node.get(leaf, (group or {}).get(leaf))
    if index is not None:
        if not isinstance(base, list) or not -len(base) <= index < len(base):
            raise InputError(f'design key {key}: {leaf}[{index}] is not an element of a list here')
        base = list(base)
        base[index] = (base[index] + value) if add else value
        node[leaf] = base
        return
    if add:
        if not isinstance(base, (int, float)) or isinstance(base, bool):
            raise InputError(f'design key {key}: {leaf} is {base!r} here, not a number to add a tolerance to '
                             '(write it as a plain SI number in the rig file)')
        value = base + value
    if leaf in _INTEGER_LEAVES:
        value = int(round(value))
    node[leaf] = value


def apply_rig_key(doc: dict, key: str, value: float, add: bool = False) -> None:
    """Set (or with ``add`` add to) the value at rig key ``key`` in the document, in place (module docstring)."""
    parts = key.split('.')[1:]
    if not parts:
        raise InputError(f'design key {key}: expected rig.<path>')
    nodes: list[tuple[Any, dict | None]] = [(doc['rig'], None)]
    for n, part in enumerate(parts):
        m = PART.match(part)
        if not m:
            raise InputError(f'design key {key}: {part!r} is not a name or name[selection]')
        name, sel = m.group(1), m.group(2)
        last = n == len(parts) - 1
        if last:
            for node, group in nodes:
                if not isinstance(node, dict):
                    raise InputError(f'design key {key}: {name} is not inside a mapping')
                if name not in node and name not in _DERIVED and (group is None or name not in group):
                    raise InputError(f'design key {key}: no {name!r} here; keys are {", ".join(sorted(node))}')
                index = None
                if sel is not None:
                    try:
                        index = int(sel)
                    except ValueError:
                        raise InputError(f'design key {key}: element [{sel}] must be an integer') from None
                _set_leaf(node, name, index, value, key, group, add)
            return
        nxt = []
        for node, _ in nodes:
            if not isinstance(node, dict) or name not in node:
                have = ', '.join(sorted(node)) if isinstance(node, dict) else 'none'
                raise InputError(f'design key {key}: no {name!r} here; keys are {have}')
            child = node[name]
            if sel is None:
                nxt.append((child, None))
            elif isinstance(child, list):
                nxt.extend((child[i], node) for i in select(child, sel, key))
            else:
                raise InputError(f'design key {key}: {name} is not a list, [{sel}] selects nothing')
        nodes = nxt


def config_override(key: str, value: float) -> dict:
    """A run-configuration key ``a.b.c`` as the nested override ``{a: {b: {c: value}}}``."""
    out: dict = {}
    node = out
    *parents, last = key.split('.')
    for p in parents:
        node = node.setdefault(p, {})
    node[last] = value
    return out


def merge(a: dict, b: dict) -> dict:
    """Nested dict ``b`` merged over ``a`` (new dict)."""
    out = copy.deepcopy(a)
    for k, v in b.items():
        out[k] = merge(out[k], v) if isinstance(v, dict) and isinstance(out.get(k), dict) else v
    return out
