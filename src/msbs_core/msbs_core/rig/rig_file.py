"""Rig description files (YAML): parse, check and convert to SI, with one-line errors naming file and key.

A value is either a plain number, read in the SI unit of its key, or a string with a unit, e.g. ``"160 mm"``,
``"886.47 g"``, ``"1.066 T"``, ``"335569.75 g*mm^2"``.  A unit of the wrong kind (``"20 A"`` for a length) is an
error, as are missing keys, unknown keys (a typo must not be ignored silently), non-numeric values and values
out of range.  Files are parsed with ``yaml.safe_load`` only.
"""
from __future__ import annotations

import difflib
import math
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from msbs_core.errors import ConfigError

#: unit symbol -> (dimension, factor to SI)
_UNITS: dict[str, tuple[str, float]] = {
    'm': ('length', 1.0), 'cm': ('length', 1e-2), 'mm': ('length', 1e-3),
    'kg': ('mass', 1.0), 'g': ('mass', 1e-3),
    'A': ('current', 1.0), 'kA': ('current', 1e3),
    'T': ('flux_density', 1.0), 'mT': ('flux_density', 1e-3),
    'kg*m^2': ('inertia', 1.0), 'g*mm^2': ('inertia', 1e-9), 'g*cm^2': ('inertia', 1e-7),
    'm/s^2': ('acceleration', 1.0),
    '1': ('count', 1.0),
}
_SI_UNIT = {'length': 'm', 'mass': 'kg', 'current': 'A', 'flux_density': 'T', 'inertia': 'kg*m^2',
            'acceleration': 'm/s^2', 'count': ''}
_QUANTITY = re.compile(r'^\s*([-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?)\s*([A-Za-z*^/0-9]+)?\s*$')


@dataclass(frozen=True)
class CoilSpec:
    name: str
    center: np.ndarray  #: (3,) m, rig frame
    axis: np.ndarray  #: (3,) unit; positive current is right-handed about it
    radius: float  #: m (mean radius of the winding)
    turns: int
    max_current: float  #: A, the amplifier's limit for this coil


@dataclass(frozen=True)
class MagnetSpec:
    name: str
    center: np.ndarray  #: (3,) m (rig frame for the rig's magnets, body frame for the model's)
    axis: np.ndarray  #: (3,) unit, direction of magnetisation
    outer_diameter: float
    inner_diameter: float
    thickness: float
    remanence: float  #: T


@dataclass(frozen=True)
class RigSpec:
    """Everything a rig file says, in SI and the REP 103 rig frame."""

    path: str
    name: str
    gravity: float
    coils: tuple[CoilSpec, ...]
    magnets: tuple[MagnetSpec, ...]
    mass: float
    inertia: np.ndarray  #: (3, 3) kg m^2, body frame about the CoM
    model_magnets: tuple[MagnetSpec, ...]
    equilibrium_guess: np.ndarray  #: (3,) m
    magnet_model: str = 'one_loop'  #: 'one_loop' (the paper's Table 2) or 'stacked'
    stacked_layers: int = 16
    turns_factor: float = 1.0  #: ampere-turns per amp = turns * turns_factor (see README "Identification")
    test_section: dict[str, float] = field(default_factory=dict)  #: half-widths / floor, m
    notes: str = ''


class _Reader:
    """Walks a parsed YAML mapping, converting and checking values; every error names file and key."""

    def __init__(self, path: Path) -> None:
        self.path = path

    def fail(self, key: str, problem: str, expected: str | None = None) -> ConfigError:
        return ConfigError(self.path, key, problem, expected)

    def mapping(self, doc: Any, key: str, allowed: set[str], required: set[str]) -> dict[str, Any]:
        if not isinstance(doc, dict):
            raise self.fail(key, f'is {type(doc).__name__}', 'a mapping')
        for k in doc:
            if k not in allowed:
                near = difflib.get_close_matches(str(k), sorted(allowed), n=1)
                hint = f' (did you mean {near[0]!r}?)' if near else ''
                raise self.fail(f'{key}.{k}' if key else str(k), f'unknown key{hint}',
                                'one of ' + ', '.join(sorted(allowed)))
        for k in sorted(required):
            if k not in doc:
                raise self.fail(f'{key}.{k}' if key else k, 'missing')
        return doc

    def quantity(self, value: Any, key: str, dimension: str, *, minimum: float | None = None,
                 exclusive_minimum: bool = False, maximum: float | None = None) -> float:
        unit_si = _SI_UNIT[dimension]
        expected = f'a number in {unit_si}' if unit_si else 'a number'
        if isinstance(value, bool):
            raise self.fail(key, f'got {value!r}', expected)
        if isinstance(value, (int, float)):
            number = float(value)
        elif isinstance(value, str):
            match = _QUANTITY.match(value)
            if not match:
                raise self.fail(key, f'{value!r} is not a number', expected + ' or "<number> <unit>"')
            number = float(match.group(1))
            unit = match.group(2)
            if unit is not None:
                if unit not in _UNITS:
                    raise self.fail(key, f'unknown unit {unit!r}', f'a {dimension} unit ({unit_si})')
                dim, factor = _UNITS[unit]
                if dim != dimension:
                    raise self.fail(key, f'unit {unit!r} is a {dim}', f'a {dimension} ({unit_si})')
                number *= factor
        else:
            raise self.fail(key, f'got {type(value).__name__} {value!r}', expected)
        if not math.isfinite(number):
            raise self.fail(key, f'{value!r} is not finite', expected)
        if minimum is not None and (number < minimum or (exclusive_minimum and number == minimum)):
            op = '>' if exclusive_minimum else '>='
            raise self.fail(key, f'{value!r} is out of range', f'{op} {minimum:g} {unit_si}'.rstrip())
        if maximum is not None and number > maximum:
            raise self.fail(key, f'{value!r} is out of range', f'<= {maximum:g} {unit_si}'.rstrip())
        return number

    def integer(self, value: Any, key: str, minimum: int) -> int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise self.fail(key, f'got {value!r}', f'an integer >= {minimum}')
        if value < minimum:
            raise self.fail(key, f'{value} is out of range', f'an integer >= {minimum}')
        return value

    def vector(self, value: Any, key: str, dimension: str, size: int = 3) -> np.ndarray:
        if not isinstance(value, (list, tuple)) or len(value) != size:
            raise self.fail(key, f'got {value!r}', f'a list of {size} numbers ({_SI_UNIT[dimension] or "-"})')
        return np.array([self.quantity(v, f'{key}[{i}]', dimension) for i, v in enumerate(value)])

    def unit_vector(self, value: Any, key: str) -> np.ndarray:
        v = self.vector(value, key, 'count')
        norm = float(np.linalg.norm(v))
        if norm == 0.0:
            raise self.fail(key, 'is the zero vector', 'a direction (it is normalised)')
        return v / norm

    def text(self, value: Any, key: str) -> str:
        if not isinstance(value, str) or not value:
            raise self.fail(key, f'got {value!r}', 'a non-empty string')
        return value


_MAGNET_KEYS = {'name', 'center', 'axis', 'outer_diameter', 'inner_diameter', 'thickness', 'remanence'}


def _magnet(r: _Reader, doc: Any, key: str) -> MagnetSpec:
    m = r.mapping(doc, key, _MAGNET_KEYS, _MAGNET_KEYS - {'inner_diameter'})
    od = r.quantity(m['outer_diameter'], f'{key}.outer_diameter', 'length', minimum=0.0, exclusive_minimum=True)
    inner = r.quantity(m.get('inner_diameter', 0.0), f'{key}.inner_diameter', 'length', minimum=0.0)
    if inner >= od:
        raise r.fail(f'{key}.inner_diameter', f'{inner:g} m is not below outer_diameter {od:g} m')
    return MagnetSpec(name=r.text(m['name'], f'{key}.name'), center=r.vector(m['center'], f'{key}.center', 'length'),
                      axis=r.unit_vector(m['axis'], f'{key}.axis'), outer_diameter=od, inner_diameter=inner,
                      thickness=r.quantity(m['thickness'], f'{key}.thickness', 'length', minimum=0.0,
                                           exclusive_minimum=True),
                      remanence=r.quantity(m['remanence'], f'{key}.remanence', 'flux_density'))


def _list(r: _Reader, value: Any, key: str, minimum: int = 1) -> list[Any]:
    if not isinstance(value, list) or len(value) < minimum:
        raise r.fail(key, f'got {value!r}', f'a list of at least {minimum} entries')
    return value


def parse_rig(doc: Any, path: Path | str = '<rig>') -> RigSpec:
    """Check and convert a parsed rig document (the mapping under the top-level ``rig:`` key)."""
    r = _Reader(Path(path))
    top = r.mapping(doc, '', {'rig'}, {'rig'})
    rig = r.mapping(top['rig'], 'rig',
                    {'name', 'gravity', 'electromagnets', 'permanent_magnets', 'model', 'magnet_model',
                     'stacked_layers', 'turns_factor', 'test_section', 'notes'},
                    {'name', 'electromagnets', 'permanent_magnets', 'model'})
    em = r.mapping(rig['electromagnets'], 'rig.electromagnets', {'radius', 'turns', 'max_current', 'coils'},
                   {'radius', 'turns', 'max_current', 'coils'})
    radius = r.quantity(em['radius'], 'rig.electromagnets.radius', 'length', minimum=0.0, exclusive_minimum=True)
    turns = r.integer(em['turns'], 'rig.electromagnets.turns', 1)
    imax = r.quantity(em['max_current'], 'rig.electromagnets.max_current', 'current', minimum=0.0,
                      exclusive_minimum=True)
    coils = []
    names: set[str] = set()
    for i, c in enumerate(_list(r, em['coils'], 'rig.electromagnets.coils')):
        key = f'rig.electromagnets.coils[{i}]'
        c = r.mapping(c, key, {'name', 'center', 'axis', 'radius', 'turns', 'max_current'}, {'name', 'center', 'axis'})
        name = r.text(c['name'], f'{key}.name')
        if name in names:
            raise r.fail(f'{key}.name', f'{name!r} is used twice', 'unique coil names')
        names.add(name)
        coils.append(CoilSpec(
            name=name, center=r.vector(c['center'], f'{key}.center', 'length'),
            axis=r.unit_vector(c['axis'], f'{key}.axis'),
            radius=r.quantity(c.get('radius', radius), f'{key}.radius', 'length', minimum=0.0, exclusive_minimum=True),
            turns=r.integer(c.get('turns', turns), f'{key}.turns', 1),
            max_current=r.quantity(c.get('max_current', imax), f'{key}.max_current', 'current', minimum=0.0,
                                   exclusive_minimum=True)))
    magnets = tuple(_magnet(r, m, f'rig.permanent_magnets[{i}]')
                    for i, m in enumerate(_list(r, rig['permanent_magnets'], 'rig.permanent_magnets', 0)))
    model = r.mapping(rig['model'], 'rig.model', {'mass', 'inertia', 'magnets', 'equilibrium_guess'},
                      {'mass', 'inertia', 'magnets'})
    inertia = r.vector(model['inertia'], 'rig.model.inertia', 'inertia')
    if np.any(inertia <= 0):
        raise r.fail('rig.model.inertia', f'{model["inertia"]!r} has a non-positive entry', 'Ixx, Iyy, Izz > 0')
    magnet_model = rig.get('magnet_model', 'one_loop')
    if magnet_model not in ('one_loop', 'stacked'):
        raise r.fail('rig.magnet_model', f'got {magnet_model!r}', "'one_loop' or 'stacked'")
    section = rig.get('test_section', {})
    section = r.mapping(section, 'rig.test_section', {'half_width_y', 'half_height_z', 'half_length_x'}, set())
    return RigSpec(
        path=str(path), name=r.text(rig['name'], 'rig.name'),
        gravity=r.quantity(rig.get('gravity', 9.80665), 'rig.gravity', 'acceleration', minimum=0.0),
        coils=tuple(coils), magnets=magnets,
        mass=r.quantity(model['mass'], 'rig.model.mass', 'mass', minimum=0.0, exclusive_minimum=True),
        inertia=np.diag(inertia),
        model_magnets=tuple(_magnet(r, m, f'rig.model.magnets[{i}]')
                            for i, m in enumerate(_list(r, model['magnets'], 'rig.model.magnets'))),
        equilibrium_guess=r.vector(model.get('equilibrium_guess', [0.0, 0.0, 0.0]), 'rig.model.equilibrium_guess',
                                   'length'),
        magnet_model=magnet_model,
        stacked_layers=r.integer(rig.get('stacked_layers', 16), 'rig.stacked_layers', 1),
        turns_factor=r.quantity(rig.get('turns_factor', 1.0), 'rig.turns_factor', 'count', minimum=0.0,
                                exclusive_minimum=True),
        test_section={k: r.quantity(v, f'rig.test_section.{k}', 'length', minimum=0.0, exclusive_minimum=True)
                      for k, v in section.items()},
        notes=str(rig.get('notes', '')))


def load_rig_spec(path: Path | str) -> RigSpec:
    """Read and check a rig file.  Raises :class:`ConfigError` with file, key and what was expected."""
    p = Path(path)
    try:
        text = p.read_text()
    except FileNotFoundError:
        raise ConfigError(p, '', 'no such file', 'a rig YAML file (e.g. config/paper_rig.yaml)') from None
    except OSError as exc:
        raise ConfigError(p, '', f'cannot read ({exc.strerror})') from None
    try:
        doc = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        mark = getattr(exc, 'problem_mark', None)
        where = f' at line {mark.line + 1}' if mark is not None else ''
        raise ConfigError(p, '', f'not valid YAML{where}') from None
    return parse_rig(doc, p)
