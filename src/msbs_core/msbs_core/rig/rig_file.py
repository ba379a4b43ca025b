"""Rig description files (YAML): parse, check and convert to SI, with one-line errors naming file and key.

A value is either a plain number, read in the SI unit of its key, or a string with a unit, e.g. ``"160 mm"``,
``"886.47 g"``, ``"1.066 T"``, ``"335569.75 g*mm^2"``.  A unit of the wrong kind (``"20 A"`` for a length) is an
error, as are missing keys, unknown keys (a typo must not be ignored silently), non-numeric values and values
out of range.  Every quantity has a physical plausibility range (:data:`LIMITS`, a coil radius of 1e300 m is
not a coil), stated in the message when a value falls outside it.  Files are read through
:func:`msbs_core.yaml_input.load_yaml` (size, encoding, aliases, duplicate keys, depth).
"""
from __future__ import annotations

import difflib
import functools
import math
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from msbs_core.errors import ConfigError
from msbs_core.yaml_input import describe, load_yaml, preview

#: unit symbol -> (dimension, factor to SI)
_UNITS: dict[str, tuple[str, float]] = {
    'm': ('length', 1.0), 'cm': ('length', 1e-2), 'mm': ('length', 1e-3),
    'kg': ('mass', 1.0), 'g': ('mass', 1e-3),
    'A': ('current', 1.0), 'kA': ('current', 1e3),
    'T': ('flux_density', 1.0), 'mT': ('flux_density', 1e-3),
    'kg*m^2': ('inertia', 1.0), 'g*mm^2': ('inertia', 1e-9), 'g*cm^2': ('inertia', 1e-7),
    'm/s^2': ('acceleration', 1.0),
    'ohm': ('resistance', 1.0), 'mohm': ('resistance', 1e-3),
    'H': ('inductance', 1.0), 'mH': ('inductance', 1e-3), 'uH': ('inductance', 1e-6),
    'V': ('voltage', 1.0), 'kV': ('voltage', 1e3),
    'rad': ('angle', 1.0), 'deg': ('angle', math.pi / 180.0),
    '1': ('count', 1.0),
}
_SI_UNIT = {'length': 'm', 'mass': 'kg', 'current': 'A', 'flux_density': 'T', 'inertia': 'kg*m^2',
            'acceleration': 'm/s^2', 'resistance': 'ohm', 'inductance': 'H', 'voltage': 'V', 'angle': 'rad',
            'count': ''}
_QUANTITY = re.compile(r'^\s*([-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?)\s*([A-Za-z*^/0-9]+)?\s*$')


@dataclass(frozen=True)
class CoilSpec:
    name: str
    center: np.ndarray  #: (3,) m, rig frame
    axis: np.ndarray  #: (3,) unit; positive current is right-handed about it
    radius: float  #: m (mean radius of the winding)
    turns: int
    max_current: float  #: A, the amplifier's limit for this coil
    resistance: float | None = None  #: ohm (given, or from the wire data); None: not stated
    inductance: float | None = None  #: H (given, or from the winding cross-section); None: not stated
    supply_voltage: float | None = None  #: V, the amplifier's output limit; None: no voltage limit
    electrical: str = ''  #: where R and L came from ('given', 'winding', ...), for the design report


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
    #: (6,) m, rad: pose half-widths about the operating point beyond which the model is lost (components/envelope)
    operating_range: np.ndarray = field(default_factory=lambda: np.array(
        [DEFAULT_POSITION] * 3 + [DEFAULT_ATTITUDE] * 3))


#: physical plausibility range (low, high, low exclusive) of every quantity of a rig file, SI; generous by
#: orders of magnitude around a wind-tunnel MSBS, tight enough that nothing downstream overflows or divides by 0
LIMITS: dict[str, tuple[float, float, bool]] = {
    'gravity': (0.0, 100.0, False),  # m/s^2
    'position': (-10.0, 10.0, False),  # m, any centre or guess in the rig / body frame
    'coil_radius': (1e-4, 10.0, False),  # m
    'turns': (1, 1_000_000, False),
    'max_current': (0.0, 1e5, True),  # A
    'diameter': (0.0, 10.0, True),  # m, magnet outer diameter
    'inner_diameter': (0.0, 10.0, False),  # m
    'thickness': (0.0, 10.0, True),  # m
    'remanence': (-3.0, 3.0, False),  # T (the strongest magnets have about 1.5 T)
    'mass': (0.0, 1000.0, True),  # kg
    'inertia': (0.0, 1000.0, True),  # kg m^2, each principal moment
    'axis': (-1e6, 1e6, False),  # direction components (normalised after)
    'stacked_layers': (1, 256, False),
    'turns_factor': (1e-3, 1e3, False),
    'half_width': (0.0, 10.0, True),  # m, test-section half-widths
    'resistance': (0.0, 1e4, True),  # ohm
    'inductance': (0.0, 100.0, True),  # H
    'supply_voltage': (0.0, 1e5, True),  # V
    'wire_diameter': (1e-5, 0.1, False),  # m, bare wire
    'winding': (1e-5, 10.0, False),  # m, winding width (radial) and height (axial)
    'range_position': (0.0, 10.0, True),  # m, operating-range half-width
    'range_attitude': (0.0, math.pi, True),  # rad, operating-range half-width
}
#: rig.model.operating_range when a rig file gives none: 3 times the 10 mm / 10 deg of Table 3's rows and of the
#: setpoint clamp (control.operating_range), about the operating point
DEFAULT_POSITION = 0.030  #: m
DEFAULT_ATTITUDE = math.radians(30.0)  #: rad
MAX_COILS = 64  #: electromagnets, permanent magnets and model magnets, each
MAX_NAME = 100  #: characters of a name
MAX_NOTES = 1_000_000  #: characters of notes (the file itself is at most 1 MB)


def _range_text(limit: tuple[float, float, bool], unit: str) -> str:
    lo, hi, open_low = limit
    return f'{"(" if open_low else "["}{lo:g}, {hi:g}]' + (f' {unit}' if unit else '')


class _Reader:
    """Walks a parsed YAML mapping, converting and checking values; every error names file and key."""

    def __init__(self, path: Path) -> None:
        self.path = path

    def fail(self, key: str, problem: str, expected: str | None = None) -> ConfigError:
        return ConfigError(self.path, key, problem, expected)

    def mapping(self, doc: Any, key: str, allowed: set[str], required: set[str]) -> dict[str, Any]:
        if not isinstance(doc, dict):
            raise self.fail(key or '<top level>', f'is {_kind(doc)}', 'a mapping')
        for k in doc:
            if k not in allowed:
                near = difflib.get_close_matches(str(k), sorted(allowed), n=1)
                hint = f' (did you mean {near[0]!r}?)' if near else ''
                name = preview(k, 40) if not isinstance(k, str) else k[:40]
                raise self.fail(f'{key}.{name}' if key else name, f'unknown key{hint}',
                                'one of ' + ', '.join(sorted(allowed)))
        for k in sorted(required):
            if k not in doc:
                raise self.fail(f'{key}.{k}' if key else k, 'missing')
        return doc

    def quantity(self, value: Any, key: str, dimension: str, limit: str) -> float:
        unit_si = _SI_UNIT[dimension]
        rng = LIMITS[limit]
        expected = 'a number in ' + _range_text(rng, unit_si)
        if isinstance(value, bool):
            raise self.fail(key, f'got {value!r}', expected)
        if isinstance(value, (int, float)):
            try:
                number = float(value)
            except OverflowError:
                raise self.fail(key, f'{preview(value)} is out of range', expected) from None
        elif isinstance(value, str):
            match = _QUANTITY.match(value) if len(value) <= 100 else None
            if not match:
                raise self.fail(key, f'{preview(value)} is not a number', expected + ' or "<number> <unit>"')
            number = float(match.group(1))
            unit = match.group(2)
            if unit is not None:
                if unit not in _UNITS:
                    raise self.fail(key, f'unknown unit {preview(unit)}', f'a {dimension} unit ({unit_si})')
                dim, factor = _UNITS[unit]
                if dim != dimension:
                    raise self.fail(key, f'unit {unit!r} is a {dim}', f'a {dimension} ({unit_si})')
                number *= factor
        else:
            raise self.fail(key, f'got {describe(value)}', expected)
        if not math.isfinite(number):
            raise self.fail(key, f'{preview(value)} is not finite', expected)
        lo, hi, open_low = rng
        if number < lo or number > hi or (open_low and number == lo):
            raise self.fail(key, f'{preview(value)} is out of range', expected)
        return number

    def integer(self, value: Any, key: str, limit: str) -> int:
        lo, hi, _ = LIMITS[limit]
        expected = f'an integer in [{int(lo)}, {int(hi)}]'
        if isinstance(value, bool) or not isinstance(value, int):
            raise self.fail(key, f'got {describe(value)}', expected)
        if not lo <= value <= hi:
            raise self.fail(key, f'{preview(value)} is out of range', expected)
        return value

    def vector(self, value: Any, key: str, dimension: str, limit: str, size: int = 3) -> np.ndarray:
        if not isinstance(value, (list, tuple)) or len(value) != size:
            raise self.fail(key, f'got {describe(value)}', f'a list of {size} numbers ({_SI_UNIT[dimension] or "-"})')
        return np.array([self.quantity(v, f'{key}[{i}]', dimension, limit) for i, v in enumerate(value)])

    def unit_vector(self, value: Any, key: str) -> np.ndarray:
        v = self.vector(value, key, 'count', 'axis')
        norm = float(np.linalg.norm(v))
        if norm == 0.0:
            raise self.fail(key, 'is the zero vector', 'a direction (it is normalised)')
        return v / norm

    def text(self, value: Any, key: str, limit: int = MAX_NAME) -> str:
        if not isinstance(value, str) or not value or len(value) > limit:
            raise self.fail(key, f'got {describe(value)}', f'a non-empty string of at most {limit} characters')
        return value


def _kind(value: Any) -> str:
    return {dict: 'a mapping', list: 'a list', type(None): 'null'}.get(type(value), type(value).__name__)


_MAGNET_KEYS = {'name', 'center', 'axis', 'outer_diameter', 'inner_diameter', 'thickness', 'remanence'}


def _magnet(r: _Reader, doc: Any, key: str) -> MagnetSpec:
    m = r.mapping(doc, key, _MAGNET_KEYS, _MAGNET_KEYS - {'inner_diameter'})
    od = r.quantity(m['outer_diameter'], f'{key}.outer_diameter', 'length', 'diameter')
    inner = r.quantity(m.get('inner_diameter', 0.0), f'{key}.inner_diameter', 'length', 'inner_diameter')
    if inner >= od:
        raise r.fail(f'{key}.inner_diameter', f'{inner:g} m is not below outer_diameter {od:g} m')
    return MagnetSpec(name=r.text(m['name'], f'{key}.name'),
                      center=r.vector(m['center'], f'{key}.center', 'length', 'position'),
                      axis=r.unit_vector(m['axis'], f'{key}.axis'), outer_diameter=od, inner_diameter=inner,
                      thickness=r.quantity(m['thickness'], f'{key}.thickness', 'length', 'thickness'),
                      remanence=r.quantity(m['remanence'], f'{key}.remanence', 'flux_density', 'remanence'))


def _list(r: _Reader, value: Any, key: str, minimum: int = 1, maximum: int = MAX_COILS) -> list[Any]:
    if not isinstance(value, list) or not minimum <= len(value) <= maximum:
        got = f'{len(value)} entries' if isinstance(value, list) else describe(value)
        raise r.fail(key, f'got {got}', f'a list of {minimum} to {maximum} entries')
    return value


def _check_inertia(r: _Reader, inertia: np.ndarray) -> None:
    """Principal moments of a rigid body obey the triangle inequality (I1 + I2 >= I3 for every order)."""
    total = float(np.sum(inertia))
    for i, name in enumerate(('Ixx', 'Iyy', 'Izz')):
        if inertia[i] > total - inertia[i] + 1e-12 * total:
            raise r.fail('rig.model.inertia', f'{name} {inertia[i]:g} kg*m^2 exceeds the sum of the other two',
                         'principal moments of a rigid body (each at most the sum of the other two)')


#: per-coil electrical keys (each may also sit at the ``electromagnets`` level as the default of every coil)
_ELECTRICAL_KEYS = ('resistance', 'inductance', 'supply_voltage', 'wire_diameter', 'wire_material', 'winding_width',
                    'winding_height')
_COIL_DEFAULT_KEYS = ('radius', 'turns', 'max_current', *_ELECTRICAL_KEYS)


def _electrical(r: _Reader, c: dict, em: dict, key: str, radius: float, turns: int) -> dict:
    """R, L, supply voltage of one coil: given values, else from the wire and winding data
    (:mod:`msbs_core.rig.electrical`); a winding too small for its turns is an error."""
    from msbs_core.rig import electrical

    def value(name: str):
        if name in c:
            return c[name], f'{key}.{name}'
        return em.get(name), f'rig.electromagnets.{name}'

    out: dict = {}
    src = []
    v, k = value('resistance')
    if v is not None:
        out['resistance'] = r.quantity(v, k, 'resistance', 'resistance')
        src.append('R given')
    v, k = value('wire_diameter')
    d = r.quantity(v, k, 'length', 'wire_diameter') if v is not None else None
    material, mk = value('wire_material')
    if material is not None and (not isinstance(material, str) or material not in electrical.RESISTIVITY):
        raise r.fail(mk, f'got {describe(material)}', 'one of ' + ', '.join(sorted(electrical.RESISTIVITY)))
    wv, wk = value('winding_width')
    hv, hk = value('winding_height')
    width = r.quantity(wv, wk, 'length', 'winding') if wv is not None else None
    height = r.quantity(hv, hk, 'length', 'winding') if hv is not None else None
    if (width is None) != (height is None):
        raise r.fail(wk if width is None else hk, 'missing', 'winding_width and winding_height together')
    if width is not None and width >= 2 * radius:
        raise r.fail(wk, f'{width:g} m is not below the mean diameter {2 * radius:g} m',
                     'a winding narrower than the coil')
    if d is not None and width is not None and turns * d * d > width * height * (1 + 1e-9):
        raise r.fail(k.rsplit('.', 1)[0] + '.wire_diameter', f'{turns} turns of {d * 1e3:g} mm wire need '
                     f'{turns * d * d * 1e6:.0f} mm^2, the winding is {width * height * 1e6:.0f} mm^2',
                     'a winding cross-section that holds the turns (square packing)')
    if 'resistance' not in out and d is not None:
        out['resistance'] = electrical.wire_resistance(radius, turns, d, material or 'copper')
        src.append(f'R from {d * 1e3:g} mm {material or "copper"} wire at 20 C')
    v, k = value('inductance')
    if v is not None:
        out['inductance'] = r.quantity(v, k, 'inductance', 'inductance')
        src.append('L given')
    elif width is not None:
        out['inductance'] = electrical.coil_inductance(radius, width, height, float(turns))
        src.append(f'L from a {width * 1e3:g} x {height * 1e3:g} mm winding (Lyle filaments)')
    v, k = value('supply_voltage')
    if v is not None:
        out['supply_voltage'] = r.quantity(v, k, 'voltage', 'supply_voltage')
        if 'resistance' not in out or 'inductance' not in out:
            raise r.fail(k, 'a voltage limit needs the coil\'s resistance and inductance',
                         'resistance and inductance (or wire_diameter, winding_width and winding_height)')
    out['electrical'] = '; '.join(src)
    return out


def parse_rig(doc: Any, path: Path | str = '<rig>') -> RigSpec:
    """Check and convert a parsed rig document (the mapping under the top-level ``rig:`` key)."""
    r = _Reader(Path(path))
    top = r.mapping(doc, '', {'rig'}, {'rig'})
    rig = r.mapping(top['rig'], 'rig',
                    {'name', 'gravity', 'electromagnets', 'permanent_magnets', 'model', 'magnet_model',
                     'stacked_layers', 'turns_factor', 'test_section', 'notes'},
                    {'name', 'electromagnets', 'model'})
    em = r.mapping(rig['electromagnets'], 'rig.electromagnets', {*_COIL_DEFAULT_KEYS, 'coils'}, {'coils'})
    coils = []
    names: set[str] = set()
    for i, c in enumerate(_list(r, em['coils'], 'rig.electromagnets.coils')):
        key = f'rig.electromagnets.coils[{i}]'
        c = r.mapping(c, key, {'name', 'center', 'axis', *_COIL_DEFAULT_KEYS}, {'name', 'center', 'axis'})
        name = r.text(c['name'], f'{key}.name')
        if name in names:
            raise r.fail(f'{key}.name', f'{name!r} is used twice', 'unique coil names')
        names.add(name)
        for k in ('radius', 'turns', 'max_current'):  # a coil's own value, else the group's (one must be given)
            if k not in c and k not in em:
                raise r.fail(f'{key}.{k}', 'missing', f'a value here or rig.electromagnets.{k} for every coil')
        where = {k: (f'{key}.{k}' if k in c else f'rig.electromagnets.{k}') for k in ('radius', 'turns', 'max_current')}
        radius = r.quantity(c.get('radius', em.get('radius')), where['radius'], 'length', 'coil_radius')
        turns = r.integer(c.get('turns', em.get('turns')), where['turns'], 'turns')
        coils.append(CoilSpec(
            name=name, center=r.vector(c['center'], f'{key}.center', 'length', 'position'),
            axis=r.unit_vector(c['axis'], f'{key}.axis'), radius=radius, turns=turns,
            max_current=r.quantity(c.get('max_current', em.get('max_current')), where['max_current'], 'current',
                                   'max_current'),
            **_electrical(r, c, em, key, radius, turns)))
    magnets = tuple(_magnet(r, m, f'rig.permanent_magnets[{i}]')
                    for i, m in enumerate(_list(r, rig.get('permanent_magnets', []), 'rig.permanent_magnets', 0)))
    model = r.mapping(rig['model'], 'rig.model', {'mass', 'inertia', 'magnets', 'equilibrium_guess',
                                                  'operating_range'}, {'mass', 'inertia', 'magnets'})
    rng = r.mapping(model.get('operating_range', {}), 'rig.model.operating_range', {'position', 'attitude'}, set())
    operating_range = np.concatenate([
        r.vector(rng.get('position', [DEFAULT_POSITION] * 3), 'rig.model.operating_range.position', 'length',
                 'range_position'),
        r.vector(rng.get('attitude', [DEFAULT_ATTITUDE] * 3), 'rig.model.operating_range.attitude', 'angle',
                 'range_attitude')])
    inertia = r.vector(model['inertia'], 'rig.model.inertia', 'inertia', 'inertia')
    _check_inertia(r, inertia)
    magnet_model = rig.get('magnet_model', 'one_loop')
    if magnet_model not in ('one_loop', 'stacked'):
        raise r.fail('rig.magnet_model', f'got {describe(magnet_model)}', "'one_loop' or 'stacked'")
    section = rig.get('test_section', {})
    section = r.mapping(section, 'rig.test_section', {'half_width_y', 'half_height_z', 'half_length_x'}, set())
    notes = rig.get('notes', '')
    if not isinstance(notes, str) or len(notes) > MAX_NOTES:
        raise r.fail('rig.notes', f'got {describe(notes)}', f'a string of at most {MAX_NOTES} characters')
    return RigSpec(
        path=str(path), name=r.text(rig['name'], 'rig.name'),
        gravity=r.quantity(rig.get('gravity', 9.80665), 'rig.gravity', 'acceleration', 'gravity'),
        coils=tuple(coils), magnets=magnets,
        mass=r.quantity(model['mass'], 'rig.model.mass', 'mass', 'mass'),
        inertia=np.diag(inertia),
        model_magnets=tuple(_magnet(r, m, f'rig.model.magnets[{i}]')
                            for i, m in enumerate(_list(r, model['magnets'], 'rig.model.magnets'))),
        equilibrium_guess=r.vector(model.get('equilibrium_guess', [0.0, 0.0, 0.0]), 'rig.model.equilibrium_guess',
                                   'length', 'position'),
        magnet_model=magnet_model,
        stacked_layers=r.integer(rig.get('stacked_layers', 16), 'rig.stacked_layers', 'stacked_layers'),
        turns_factor=r.quantity(rig.get('turns_factor', 1.0), 'rig.turns_factor', 'count', 'turns_factor'),
        test_section={k: r.quantity(v, f'rig.test_section.{k}', 'length', 'half_width')
                      for k, v in section.items()},
        notes=notes, operating_range=operating_range)


def load_rig_spec(path: Path | str) -> RigSpec:
    """Read and check a rig file.  Raises :class:`ConfigError` with file, key and what was expected.

    A file read before and unchanged since (same size and modification time) is not parsed again: one run builds
    its components from the same rig file several times, a design sweep hundreds of times."""
    p = Path(path)
    try:
        st = p.stat()
    except OSError:
        return _load_rig_spec(p)  # the reader names what is wrong with the path
    return _cached_rig_spec(str(p.resolve()), st.st_mtime_ns, st.st_size, p)


@functools.lru_cache(maxsize=32)
def _cached_rig_spec(resolved: str, mtime_ns: int, size: int, path: Path) -> RigSpec:
    return _load_rig_spec(path)


def _load_rig_spec(p: Path) -> RigSpec:
    return parse_rig(load_yaml(p, 'rig YAML file (e.g. config/paper_rig.yaml)'), p)
