"""The run configuration (``config/sim.yaml``): loaded, merged over the shipped defaults, validated.

A user file needs only the keys it changes; every value is checked here, so the rest of the package can trust
it.  Errors are :class:`~msbs_core.errors.ConfigError` naming the file, the dotted key and what was expected.
"""
from __future__ import annotations

import copy
import math
from pathlib import Path
from typing import Any

import yaml

from msbs_core.errors import ConfigError
from msbs_core.paths import config_dir


def default_config_file() -> Path:
    return config_dir() / 'sim.yaml'


def _read(path: Path) -> dict:
    try:
        doc = yaml.safe_load(Path(path).read_text())
    except OSError as exc:
        raise ConfigError(path, '', f'cannot read ({exc.strerror})') from None
    except yaml.YAMLError as exc:
        raise ConfigError(path, '', f'not valid YAML ({exc})') from None
    if doc is None:
        return {}
    if not isinstance(doc, dict):
        raise ConfigError(path, '', f'top level is {type(doc).__name__}', 'a mapping')
    return doc


def _merge(base: dict, override: dict, path: Path, prefix: str = '') -> dict:
    out = copy.deepcopy(base)
    for key, value in override.items():
        dotted = f'{prefix}{key}'
        if key not in base:
            raise ConfigError(path, dotted, 'unknown key', f'one of {sorted(base)}')
        if isinstance(base[key], dict) and isinstance(value, dict):
            out[key] = _merge(base[key], value, path, dotted + '.')
        else:
            out[key] = value
    return out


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
            node = node[part]
        return node

    _get = get

    def number(self, dotted: str, *, positive: bool = False, nonneg: bool = False) -> float:
        v = self._get(dotted)
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
            raise ConfigError(self.source, dotted, f'got {v!r}', 'a finite number')
        if positive and not v > 0:
            raise ConfigError(self.source, dotted, f'got {v!r}', 'a number > 0')
        if nonneg and v < 0:
            raise ConfigError(self.source, dotted, f'got {v!r}', 'a number >= 0')
        return float(v)

    def vector(self, dotted: str, n: int | None = 6, *, nonneg: bool = False) -> list[float]:
        v = self._get(dotted)
        ok = isinstance(v, list) and (n is None or len(v) == n) and len(v) > 0 and all(
            isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x) for x in v)
        if ok and nonneg:
            ok = all(x >= 0 for x in v)
        if not ok:
            what = f'a list of {n} finite numbers' if n else 'a non-empty list of finite numbers'
            raise ConfigError(self.source, dotted, f'got {v!r}', what + (' >= 0' if nonneg else ''))
        return [float(x) for x in v]

    def choice(self, dotted: str, options: tuple[str, ...]) -> str:
        v = self._get(dotted)
        if v not in options:
            raise ConfigError(self.source, dotted, f'got {v!r}', f'one of {list(options)}')
        return v

    def _validate(self) -> None:
        for key in ('control.rate', 'control.bandwidth_hz', 'control.damping', 'control.derivative_filter_hz',
                    'sensor.rate', 'plant.body.radius', 'plant.body.length',
                    'experiments.step.hold', 'experiments.drag.average', 'experiments.calibrate.average'):
            self.number(key, positive=True)
        for key in ('control.min_phase_margin_deg', 'control.min_gain_margin_db', 'sensor.latency',
                    'amplifier.delay', 'amplifier.tau', 'experiments.step.settle', 'experiments.drag.settle',
                    'experiments.calibrate.settle'):
            self.number(key, nonneg=True)
        self.choice('control.feedforward', ('stiffness', 'none'))
        self.choice('plant.model', ('linear', 'coil'))
        self.choice('plant.table', ('paper', 'rig'))
        sub = self._get('plant.substeps')
        if isinstance(sub, bool) or not isinstance(sub, int) or sub < 1:
            raise ConfigError(self.source, 'plant.substeps', f'got {sub!r}', 'an integer >= 1')
        for key in ('control.operating_range', 'sensor.noise_std', 'sensor.resolution',
                    'experiments.calibrate.full_scale'):
            self.vector(key, nonneg=True)
        if self._get('amplifier.limit') is not None:  # null: the rig file's max_current
            self.number('amplifier.limit', positive=True)
        if self._get('plant.initial_pose') is not None:  # null: the equilibrium
            self.vector('plant.initial_pose')
        self.vector('experiments.step.amplitude')
        self.vector('experiments.drag.levels', None)
        self.vector('experiments.calibrate.pitch_deg', None)
        for key in ('experiments.calibrate.fit_loads', 'experiments.calibrate.test_loads'):
            v = self._get(key)
            if isinstance(v, bool) or not isinstance(v, int) or v < 1:
                raise ConfigError(self.source, key, f'got {v!r}', 'an integer >= 1')
        gains = self._get('control.gains')
        if gains is not None:
            if not isinstance(gains, dict) or set(gains) != {'kp', 'kd'}:
                raise ConfigError(self.source, 'control.gains', f'got {gains!r}', 'null or {kp: [6], kd: [6]}')
            self.vector('control.gains.kp')
            self.vector('control.gains.kd')
        if not isinstance(self._get('plant.stop_on_touchdown'), bool):
            raise ConfigError(self.source, 'plant.stop_on_touchdown', 'not a boolean', 'true or false')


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
