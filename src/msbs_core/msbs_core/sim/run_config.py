"""The run configuration (``config/sim.yaml``): loaded, merged over the shipped defaults, validated.

A user file needs only the keys it changes; every value is checked here, so the rest of the package can trust
it, against a physical plausibility range (:data:`RANGES`) stated in the message.  Errors are
:class:`~msbs_core.errors.ConfigError` naming the file, the dotted key and what was expected.
"""
from __future__ import annotations

import copy
import difflib
import math
from pathlib import Path
from typing import Any

from msbs_core.errors import ConfigError
from msbs_core.paths import config_dir
from msbs_core.yaml_input import describe, load_yaml, preview

#: longest experiment a run config may describe (s simulated); the command lines use the same maximum
MAX_DURATION = 3600.0
#: fewest control periods in an averaging or RMSE window (fewer gives an empty window, a NaN result)
MIN_WINDOW_PERIODS = 10

#: physical plausibility range (low, high, low exclusive) of every number of the run config, SI; at least as wide
#: as the ROS parameters that map onto these keys (msbs_ros.node_defaults.PARAM_KEYS), so a node's accepted
#: parameter never fails here
RANGES: dict[str, tuple[float, float, bool]] = {
    'control.rate': (1.0, 20_000.0, False),  # Hz
    'control.bandwidth_hz': (0.0, 200.0, True),  # Hz
    'control.damping': (0.0, 5.0, True),
    'control.derivative_filter_hz': (0.0, 1e5, True),  # Hz
    'control.min_phase_margin_deg': (0.0, 90.0, False),
    'control.min_gain_margin_db': (0.0, 60.0, False),
    'control.operating_range': (0.0, 1.0, False),  # m, rad per element
    'control.gains.kp': (-1e7, 1e7, False),
    'control.gains.kd': (0.0, 1e6, False),
    'plant.initial_pose': (-1.0, 1.0, False),  # m, rad per element
    'plant.body.radius': (0.0, 1.0, True),  # m
    'plant.body.length': (0.0, 10.0, True),  # m
    'sensor.rate': (1.0, 100_000.0, False),  # Hz
    'sensor.noise_std': (0.0, 0.1, False),  # m, rad
    'sensor.resolution': (0.0, 0.1, False),  # m, rad
    'sensor.latency': (0.0, 0.1, False),  # s
    'amplifier.delay': (0.0, 0.1, False),  # s
    'amplifier.tau': (0.0, 1.0, False),  # s
    'amplifier.limit': (0.0, 1000.0, True),  # A
    'experiments.step.settle': (0.0, 600.0, False),  # s
    'experiments.step.amplitude': (-1.0, 1.0, False),  # m, rad
    'experiments.step.hold': (0.0, 600.0, True),  # s
    'experiments.drag.levels': (-100.0, 100.0, False),  # N
    'experiments.drag.settle': (0.0, 600.0, False),
    'experiments.drag.average': (0.0, 600.0, True),
    'experiments.calibrate.full_scale': (0.0, 1000.0, True),  # N, N m
    'experiments.calibrate.settle': (0.0, 600.0, False),
    'experiments.calibrate.average': (0.0, 600.0, True),
    'experiments.calibrate.pitch_deg': (-45.0, 45.0, False),
}
INTEGERS = {'plant.substeps': (1, 1000), 'experiments.calibrate.fit_loads': (1, 10_000),
            'experiments.calibrate.test_loads': (1, 10_000)}
MAX_LIST = 1000  #: entries of a list (drag levels, pitch angles)


def default_config_file() -> Path:
    return config_dir() / 'sim.yaml'


def _read(path: Path) -> dict:
    doc = load_yaml(path, 'run configuration YAML file (e.g. config/sim.yaml)')
    if doc is None:
        return {}
    if not isinstance(doc, dict):
        raise ConfigError(path, '', f'top level is {_kind(doc)}', 'a mapping')
    return doc


def _kind(value: Any) -> str:
    return {dict: 'a mapping', list: 'a list', type(None): 'null'}.get(type(value), type(value).__name__)


def _merge(base: dict, override: dict, path: Path, prefix: str = '') -> dict:
    out = copy.deepcopy(base)
    for key, value in override.items():
        dotted = f'{prefix}{key}'
        if key not in base:
            near = difflib.get_close_matches(str(key), [str(k) for k in base], n=1)
            hint = f' (did you mean {near[0]!r}?)' if near else ''
            raise ConfigError(path, preview(dotted, 60) if not isinstance(key, str) else dotted[:80],
                              f'unknown key{hint}', f'one of {sorted(base)}')
        if isinstance(base[key], dict):
            if not isinstance(value, dict):
                raise ConfigError(path, dotted, f'is {describe(value)}',
                                  f'a mapping of {", ".join(sorted(base[key]))}')
            out[key] = _merge(base[key], value, path, dotted + '.')
        else:
            out[key] = value
    return out


def _range_text(rng: tuple[float, float, bool]) -> str:
    lo, hi, open_low = rng
    return f'{"(" if open_low else "["}{lo:g}, {hi:g}]'


def _finite(v: Any) -> bool:
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        return False
    try:
        return math.isfinite(v)
    except OverflowError:  # an integer beyond float range
        return False


class RunConfig:
    """Validated run configuration; ``cfg['control']['rate']``-style access to the merged document.

    ``source`` is the file it came from (for error messages).
    """

    def __init__(self, doc: dict, source: str) -> None:
        self.doc = doc
        self.source = source
        self._validate()

    def __getitem__(self, key: str) -> Any:
        return self.doc[key]

    def get(self, dotted: str) -> Any:
        """The value at a dotted key, e.g. ``get('control.rate')`` (KeyError naming the part if absent)."""
        node: Any = self.doc
        for part in dotted.split('.'):
            if not isinstance(node, dict) or part not in node:
                raise ConfigError(self.source, dotted, 'missing', 'see config/sim.yaml')
            node = node[part]
        return node

    _get = get

    def _range(self, dotted: str) -> tuple[float, float, bool] | None:
        return RANGES.get(dotted) or RANGES.get(dotted.rsplit('.', 1)[0])

    def _set(self, dotted: str, value: Any) -> None:
        *parents, last = dotted.split('.')
        node = self.doc
        for part in parents:
            node = node[part]
        node[last] = value

    def number(self, dotted: str, *, positive: bool = False, nonneg: bool = False) -> float:
        v = self._get(dotted)
        rng = self._range(dotted)
        what = 'a finite number' + (f' in {_range_text(rng)}' if rng else '')
        if not _finite(v):
            raise ConfigError(self.source, dotted, f'got {describe(v)}', what)
        if positive and not v > 0:
            raise ConfigError(self.source, dotted, f'got {describe(v)}', 'a number > 0')
        if nonneg and v < 0:
            raise ConfigError(self.source, dotted, f'got {describe(v)}', 'a number >= 0')
        if rng is not None:
            lo, hi, open_low = rng
            if v < lo or v > hi or (open_low and v == lo):
                raise ConfigError(self.source, dotted, f'{preview(v)} is out of range', what)
        return float(v)

    def vector(self, dotted: str, n: int | None = 6, *, nonneg: bool = False) -> list[float]:
        v = self._get(dotted)
        rng = self._range(dotted)
        ok = isinstance(v, list) and (n is None or len(v) == n) and 0 < len(v) <= MAX_LIST and all(
            _finite(x) for x in v)
        if ok and nonneg:
            ok = all(x >= 0 for x in v)
        if ok and rng is not None:
            lo, hi, open_low = rng
            ok = all(lo <= x <= hi and not (open_low and x == lo) for x in v)
        if not ok:
            what = f'a list of {n} finite numbers' if n else f'a list of 1 to {MAX_LIST} finite numbers'
            what += (' >= 0' if nonneg else '') + (f', each in {_range_text(rng)}' if rng else '')
            raise ConfigError(self.source, dotted, f'got {describe(v)}', what)
        return [float(x) for x in v]

    def integer(self, dotted: str) -> int:
        v = self._get(dotted)
        lo, hi = INTEGERS[dotted]
        if isinstance(v, bool) or not isinstance(v, int) or not lo <= v <= hi:
            raise ConfigError(self.source, dotted, f'got {describe(v)}', f'an integer in [{lo}, {hi}]')
        return v

    def choice(self, dotted: str, options: tuple[str, ...]) -> str:
        v = self._get(dotted)
        if not isinstance(v, str) or v not in options:
            raise ConfigError(self.source, dotted, f'got {describe(v)}', f'one of {list(options)}')
        return v

    def durations(self) -> dict[str, float]:
        """Simulated length (s) of each experiment as this config describes it (the schedules' lengths)."""
        e = self.doc['experiments']
        s, d, c = e['step'], e['drag'], e['calibrate']
        loads = c['fit_loads'] + c['test_loads']
        return {'step': s['settle'] + 12.0 * s['hold'],
                'drag': len(d['levels']) * (d['settle'] + d['average']),
                'calibrate': loads * (c['settle'] + c['average'])
                + len(c['pitch_deg']) * (2 * c['settle'] + c['average'])}

    def _validate(self) -> None:
        for key in ('control.rate', 'control.bandwidth_hz', 'control.damping', 'control.derivative_filter_hz',
                    'sensor.rate', 'plant.body.radius', 'plant.body.length',
                    'experiments.step.hold', 'experiments.drag.average', 'experiments.calibrate.average'):
            self.number(key, positive=True)
        for key in ('control.min_phase_margin_deg', 'control.min_gain_margin_db', 'sensor.latency',
                    'amplifier.delay', 'experiments.step.settle', 'experiments.drag.settle',
                    'experiments.calibrate.settle'):
            self.number(key, nonneg=True)
        self.choice('control.feedforward', ('stiffness', 'none'))
        self.choice('plant.model', ('linear', 'coil'))
        self.choice('plant.table', ('paper', 'rig'))
        for key in INTEGERS:
            self.integer(key)
        for key in ('control.operating_range', 'sensor.noise_std', 'sensor.resolution',
                    'experiments.calibrate.full_scale'):
            self.vector(key, nonneg=True)
        if self._get('amplifier.tau') is not None:  # null: the coils' L/R from the rig file
            self.number('amplifier.tau', nonneg=True)
        if self._get('amplifier.limit') is not None:  # null: the rig file's max_current
            self.number('amplifier.limit', positive=True)
        if self._get('plant.initial_pose') is not None:  # null: the equilibrium
            self.vector('plant.initial_pose')
        self.vector('experiments.step.amplitude')
        self.vector('experiments.drag.levels', None)
        self.vector('experiments.calibrate.pitch_deg', None)
        gains = self._get('control.gains')
        if gains is not None:
            if not isinstance(gains, dict) or set(gains) != {'kp', 'kd'}:
                raise ConfigError(self.source, 'control.gains', f'got {describe(gains)}', 'null or {kp: [6], kd: [6]}')
            self.vector('control.gains.kp')
            self.vector('control.gains.kd')
        # integers where the shipped file has floats become floats, so every consumer (a ROS node declaring its
        # parameters with these defaults, for one) sees the type of the shipped file
        for key in RANGES:
            value = self._get(key) if key != 'control.gains.kp' and key != 'control.gains.kd' else None
            if isinstance(value, list):
                self._set(key, [float(v) for v in value])
            elif isinstance(value, int) and not isinstance(value, bool):
                self._set(key, float(value))
        if gains is not None:
            for key in ('control.gains.kp', 'control.gains.kd'):
                self._set(key, self.vector(key))
        if not isinstance(self._get('plant.stop_on_touchdown'), bool):
            raise ConfigError(self.source, 'plant.stop_on_touchdown', 'not a boolean', 'true or false')
        rig_file = self._get('plant.rig_file')
        if rig_file is not None and (not isinstance(rig_file, str) or not rig_file or len(rig_file) > 4096):
            raise ConfigError(self.source, 'plant.rig_file', f'got {describe(rig_file)}', 'null or a file path')
        period = 1.0 / self.number('control.rate')
        for key in ('experiments.step.hold', 'experiments.drag.average', 'experiments.calibrate.average'):
            if self.number(key) < MIN_WINDOW_PERIODS * period:
                raise ConfigError(self.source, key, f'{self.number(key):g} s is shorter than {MIN_WINDOW_PERIODS} '
                                  f'control periods', f'at least {MIN_WINDOW_PERIODS * period:g} s at '
                                  f'control.rate {1 / period:g} Hz (else the window holds no samples)')
        for name, length in self.durations().items():
            if length > MAX_DURATION:
                raise ConfigError(self.source, f'experiments.{name}', f'describes a {length:g} s run',
                                  f'at most {MAX_DURATION:g} s simulated')


def load_run_config(path: str | Path | None = None, overrides: dict | None = None) -> RunConfig:
    """The shipped ``sim.yaml``, with the file at ``path`` and then ``overrides`` (a nested dict) merged over it."""
    default = default_config_file()
    doc = _read(default)
    source = str(default)
    if path is not None:
        doc = _merge(doc, _read(Path(path)), Path(path))
        source = str(path)
    if overrides:
        doc = _merge(doc, overrides, Path(source))
    return RunConfig(doc, source)
