"""The bad-input corpus: generated rig files, run configs, ROS parameter files and command lines, and its runner.

Every case is a command line of ``msbs`` plus the files it reads.  The documented outcome of a bad input is exit
code 2 with one line on stderr, no traceback, within 5 s, every input file unchanged (hash and mtime), and no node
started (``msbs launch`` never builds its Supervisor, ``msbs run`` never imports its node).  A few good inputs
(``expect=0``, or ``'started'`` for a good params file) keep the runner honest.  ``run_case`` runs one case in
this process; ``run_isolated`` runs it in a forked child with a timeout and a memory limit, so the same corpus
measures hangs and memory blow-ups of an older checkout (``test/bench/bench_badinput.py``).
"""
from __future__ import annotations

import contextlib
import copy
import hashlib
import io
import math
import os
import time
import traceback
import warnings
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

REPO = Path(__file__).resolve().parents[2]
RIG = yaml.safe_load((REPO / 'config' / 'paper_rig.yaml').read_text())
NAN, INF = float('nan'), float('inf')
HUGE_INT = 10**400  #: beyond float range (float() raises OverflowError)


@dataclass
class Case:
    """One bad input: ``argv`` of ``msbs`` ('{d}' is the case's folder), the files written there first."""

    name: str
    kind: str  #: rig | run_config | params | table | cli
    argv: list[str]
    files: dict[str, bytes] = field(default_factory=dict)
    env: dict[str, str] = field(default_factory=dict)
    expect: Any = 2  #: exit code, or 'started' (the good inputs of msbs launch / run: a node would start)
    inputs: tuple[str, ...] = ()  #: other paths read (checked unchanged), '{d}' allowed


@dataclass
class Outcome:
    code: Any  #: exit code, or 'traceback' | 'started' | 'hang' | 'killed'
    stdout: str
    stderr: str
    seconds: float
    changed: list[str]
    detail: str = ''  #: the traceback, if any

    def problems(self, case: Case, budget: float = 5.0) -> list[str]:
        """Why this outcome is not the documented one (empty: it is)."""
        out = []
        if self.code != case.expect:
            out.append(f'exit {self.code}, expected {case.expect}: {self.detail[-300:] or self.stderr[-300:]}')
        lines = [line for line in self.stderr.splitlines() if line.strip()]
        if case.expect == 2 and len(lines) != 1:
            out.append(f'{len(lines)} lines on stderr: {self.stderr[-300:]!r}')
        if 'Traceback' in self.stderr or 'Traceback' in self.stdout:
            out.append('a traceback was printed')
        if self.seconds > budget:
            out.append(f'took {self.seconds:.1f} s')
        if self.changed:
            out.append(f'changed inputs: {self.changed}')
        return out


# -- writing YAML -------------------------------------------------------------------------------------------------
def _dump(doc: Any) -> bytes:
    return yaml.safe_dump(doc, sort_keys=False, width=10_000).encode()


def _set(doc: Any, path: tuple, value: Any) -> Any:
    out = copy.deepcopy(doc)
    node = out
    for key in path[:-1]:
        node = node[key]
    if value is _DELETE:
        del node[path[-1]]
    else:
        node[path[-1]] = value
    return out


_DELETE = object()
_ALIAS_BOMB = ('a: &a ["x","x","x","x","x","x","x","x","x"]\nb: &b [*a,*a,*a,*a,*a,*a,*a,*a,*a]\n'
               'c: &c [*b,*b,*b,*b,*b,*b,*b,*b,*b]\nd: &d [*c,*c,*c,*c,*c,*c,*c,*c,*c]\n'
               'e: &e [*d,*d,*d,*d,*d,*d,*d,*d,*d]\nf: &f [*e,*e,*e,*e,*e,*e,*e,*e,*e]\n'
               'g: &g [*f,*f,*f,*f,*f,*f,*f,*f,*f]\nh: &h [*g,*g,*g,*g,*g,*g,*g,*g,*g]\n'
               'i: &i [*h,*h,*h,*h,*h,*h,*h,*h,*h]\n')


def _bomb(levels: int = 9) -> str:
    """A billion-laughs value in flow style: 9 anchors, each a list of 9 aliases of the one before (9**9 leaves)."""
    parts = ['&l0 [' + ','.join(['"lol"'] * 9) + ']']
    parts += [f'&l{n} [' + ','.join([f'*l{n - 1}'] * 9) + ']' for n in range(1, levels)]
    return '[' + ', '.join(parts) + ']'


# -- rig files ------------------------------------------------------------------------------------------------------
_POSITIVE_BAD = {'1e300': 1e300, 'negative': -1.0, 'zero': 0.0, 'nan': NAN, 'inf': INF, 'huge int': HUGE_INT,
                 'string': 'abc', 'null': None, 'list': [1, 2], 'mapping': {'a': 1}, 'bool': True,
                 'unit mismatch': '5 A', '1e300 with unit': '1e300 m', 'beyond 10 m': '11 m'}
_VECTOR_BAD = {'1e300 component': [1e300, 0, 0], 'two entries': [0, 1], 'four entries': [0, 0, 0, 0],
               'nan component': [NAN, 0, 0], 'string': 'centre', 'null': None, 'mapping': {'x': 0},
               'nested list': [[0, 0, 0]], 'huge int component': [HUGE_INT, 0, 0], 'beyond 10 m': ['20 m', 0, 0]}
_AXIS_BAD = {'zero': [0, 0, 0], '1e300 components': [1e300, 1e300, 0], 'nan': [NAN, 0, 1], 'string': 'up',
             'two entries': [1, 0], 'null': None}
_COUNT_BAD = {'zero': 0, 'negative': -5, 'float': 1.5, 'huge': 10**7, 'string': '255', 'null': None, 'list': [1],
              'bool': True, 'huge int': HUGE_INT}


def _rig_cases() -> list[Case]:
    cases: list[tuple[str, bytes]] = []
    em, pm, mm = ('rig', 'electromagnets'), ('rig', 'permanent_magnets', 0), ('rig', 'model', 'magnets', 0)
    positive = {'em.radius': em + ('radius',), 'em.max_current': em + ('max_current',),
                'coil0.radius': em + ('coils', 0, 'radius'), 'pm.outer_diameter': pm + ('outer_diameter',),
                'pm.thickness': pm + ('thickness',), 'model.mass': ('rig', 'model', 'mass'),
                'mm.thickness': mm + ('thickness',), 'section.half_width_y': ('rig', 'test_section', 'half_width_y')}
    for label, path in positive.items():
        bad = dict(_POSITIVE_BAD)
        if 'current' in label:
            bad['unit mismatch'] = '5 m'
            bad.pop('beyond 10 m')
            bad['1e300 with unit'] = '1e300 A'
        if 'mass' in label:
            bad.update({'unit mismatch': '5 m', '1e300 with unit': '1e300 kg', 'beyond 10 m': '2000 kg'})
        for name, value in bad.items():
            cases.append((f'{label} {name}', _dump(_set(RIG, path, value))))
    vectors = {'coil0.center': em + ('coils', 0, 'center'), 'pm.center': pm + ('center',),
               'mm.center': mm + ('center',), 'model.equilibrium_guess': ('rig', 'model', 'equilibrium_guess')}
    for label, path in vectors.items():
        for name, value in _VECTOR_BAD.items():
            cases.append((f'{label} {name}', _dump(_set(RIG, path, value))))
    for label, path in {'coil0.axis': em + ('coils', 0, 'axis'), 'pm.axis': pm + ('axis',),
                        'mm.axis': mm + ('axis',)}.items():
        for name, value in _AXIS_BAD.items():
            cases.append((f'{label} {name}', _dump(_set(RIG, path, value))))
    for label, path in {'em.turns': em + ('turns',), 'coil0.turns': em + ('coils', 0, 'turns'),
                        'stacked_layers': ('rig', 'stacked_layers')}.items():
        for name, value in _COUNT_BAD.items():
            cases.append((f'{label} {name}', _dump(_set(RIG, path, value))))
    cases.append(('stacked_layers 1e6 with the stacked model',
                  _dump(_set(_set(RIG, ('rig', 'magnet_model'), 'stacked'), ('rig', 'stacked_layers'), 10**6))))
    for label, path in {'pm.remanence': pm + ('remanence',), 'mm.remanence': mm + ('remanence',)}.items():
        for name, value in {'1e300': 1e300, 'nan': NAN, '5 T': 5.0, 'string': 'strong', 'null': None,
                            'unit mismatch': '1 m', 'huge int': HUGE_INT}.items():
            cases.append((f'{label} {name}', _dump(_set(RIG, path, value))))
    inertia = ('rig', 'model', 'inertia')
    for name, value in {'1e300': [1, 1, 1e300], 'zero': [0, 1, 1], 'negative': [-1, 1, 1], 'two': [1, 1],
                        'triangle inequality': [1, 1, 5], 'string': 'x', 'null': None, 'nan': [NAN, 1, 1]}.items():
        cases.append((f'inertia {name}', _dump(_set(RIG, inertia, value))))
    for name, value in {'1e300': 1e300, 'negative': -9.81, 'nan': NAN, 'string': 'down', 'null': None,
                        '1000': 1000}.items():
        cases.append((f'gravity {name}', _dump(_set(RIG, ('rig', 'gravity'), value))))
    for name, value in {'zero': 0, 'negative': -1, '1e300': 1e300, 'nan': NAN, 'null': None}.items():
        cases.append((f'turns_factor {name}', _dump(_set(RIG, ('rig', 'turns_factor'), value))))
    for name, value in {'number': 5, 'unknown': 'magic', 'null': None, 'list': ['stacked']}.items():
        cases.append((f'magnet_model {name}', _dump(_set(RIG, ('rig', 'magnet_model'), value))))
    for name, value in {'list': ['a', 'b'], 'mapping': {'a': 1}, 'number': 5}.items():
        cases.append((f'notes {name}', _dump(_set(RIG, ('rig', 'notes'), value))))
    for name, value in {'list': ['a'], 'empty': '', 'null': None, 'number': 5, 'very long': 'x' * 1000}.items():
        cases.append((f'name {name}', _dump(_set(RIG, ('rig', 'name'), value))))
    structural = {
        'rig null': {'rig': None}, 'rig list': {'rig': []}, 'rig string': {'rig': 'x'},
        'electromagnets list': _set(RIG, em, []), 'electromagnets null': _set(RIG, em, None),
        'coils mapping': _set(RIG, em + ('coils',), {}), 'coils empty': _set(RIG, em + ('coils',), []),
        'coil a number': _set(RIG, em + ('coils',), [5]),
        'coils 100': _set(RIG, em + ('coils',), [dict(RIG['rig']['electromagnets']['coils'][0], name=f'c{i}')
                                                  for i in range(100)]),
        'permanent_magnets mapping': _set(RIG, ('rig', 'permanent_magnets'), {}),
        'model a number': _set(RIG, ('rig', 'model'), 5), 'model magnets empty': _set(RIG, mm[:-1], []),
        'model magnets null': _set(RIG, mm[:-1], None), 'top level list': [RIG],
        'unknown top key': dict(RIG, extra=1), 'duplicate coil name': _set(RIG, em + ('coils', 1, 'name'), 'coil0'),
        'typo key': _set(_set(RIG, em + ('turn',), 255), em + ('turns',), _DELETE),
        'mass missing': _set(RIG, ('rig', 'model', 'mass'), _DELETE),
        'test_section list': _set(RIG, ('rig', 'test_section'), [1, 2]),
        'test_section unknown key': _set(RIG, ('rig', 'test_section', 'width'), 0.2),
        'inner above outer': _set(RIG, pm + ('inner_diameter',), '200 mm'),
        'mapping key': {'rig': {(1, 2): 3}} if False else {'rig': {'[1, 2]': 3}},
    }
    for name, doc in structural.items():
        cases.append((name, _dump(doc)))
    text = (REPO / 'config' / 'paper_rig.yaml').read_text()
    textual = {
        'duplicate key mass': text.replace('    mass:', '    mass: 886.47 g\n    mass:', 1),
        'alias bomb in notes': text + f'  notes: {_bomb()}\n',
        'alias bomb in a centre': text.replace('center: [0.095004021, -0.094986773, 0.184812460]',
                                               f'center: {_bomb()}', 1),
        'simple alias': text.replace('  gravity: 9.80665', '  gravity: &g 9.80665\n  turns_factor_x: *g'),
        'merge key': text.replace('  gravity: 9.80665', '  base: &b {gravity: 9.8}\n  <<: *b'),
        'deep nesting': text.replace('  gravity: 9.80665', '  gravity: ' + '[' * 5000 + ']' * 5000),
        'deep nesting mapping': text.replace('  gravity: 9.80665', '  gravity: ' + '{a: ' * 3000 + '1' + '}' * 3000),
        'python tag': text.replace('  gravity: 9.80665', '  gravity: !!python/object/apply:os.system ["true"]'),
        'multi document': text + '---\nrig: {}\n',
        'tab indentation': text.replace('  gravity: 9.80665', '\tgravity: 9.80665'),
        'unclosed bracket': text.replace('[0, 0, -1]}', '[0, 0, -1}', 1),
        'just rig': 'rig:\n',
        'nul byte': text.replace('paper-rig', 'paper\x00rig'),
        'int beyond 4300 digits': text.replace('  gravity: 9.80665', '  gravity: ' + '9' * 5000),
        'hex int beyond float': text.replace('  gravity: 9.80665', '  gravity: 0x' + 'f' * 5000),
        'notes 2 MB': text + '  notes: "' + 'x' * 2_000_000 + '"\n',
        'comments 2 MB': text + ('# padding\n' * 200_000),
        'empty file': '',
        'only a comment': '# nothing\n',
        'binary-looking text': text.replace('paper-rig', '\x07\x08\x1b'),
    }
    for name, t in textual.items():
        cases.append((name, t.encode()))
    raw = {
        'latin-1 notes': text.replace('paper-rig', 'paper-rig') + '  notes: "caf\xe9"\n',
        'utf-16': text,
        'random bytes': None,
    }
    cases.append(('latin-1 notes', raw['latin-1 notes'].encode('latin-1')))
    cases.append(('utf-16', text.encode('utf-16')))
    cases.append(('random bytes', bytes(range(256)) * 40))
    out = []
    for i, (name, data) in enumerate(cases):
        verb = ['model', '--config'] if i % 3 == 0 else ['field', '--at', '0', '0', '0', '--config']
        out.append(Case(f'rig: {name}', 'rig', ['msbs', *verb, '{d}/rig.yaml'], {'rig.yaml': data}))
    for name, path in {'missing file': '{d}/none.yaml', 'a folder': '{d}', 'dev zero': '/dev/zero',
                       'dev null': '/dev/null', 'symlink loop': '{d}/loop.yaml'}.items():
        out.append(Case(f'rig: {name}', 'rig', ['msbs', 'model', '--config', path]))
    out.append(Case('rig: good file (control)', 'rig', ['msbs', 'field', '--at', '0', '0', '0', '--config',
                                                        '{d}/rig.yaml'], {'rig.yaml': _dump(RIG)}, expect=0))
    return out


# -- run configurations ---------------------------------------------------------------------------------------------
def _config_cases() -> list[Case]:
    scalar_bad = {'1e300': 1e300, 'zero': 0.0, 'negative': -1.0, 'nan': NAN, 'string': 'fast', 'null': None,
                  'list': [1], 'huge int': HUGE_INT}
    keys = {
        'control.rate': scalar_bad, 'control.bandwidth_hz': scalar_bad, 'control.damping': scalar_bad,
        'control.derivative_filter_hz': scalar_bad, 'sensor.rate': scalar_bad,
        'sensor.latency': {'1e300': 1e300, 'negative': -1.0, 'nan': NAN, 'one second': 1.0, 'string': 'x'},
        'amplifier.delay': {'1e300': 1e300, 'negative': -1.0, 'nan': NAN, 'string': 'x'},
        'amplifier.tau': {'1e300': 1e300, 'negative': -1.0, 'inf': INF},
        'amplifier.limit': {'1e300': 1e300, 'zero': 0.0, '1e-300 rounded': 0, 'string': '40 A'},
        'experiments.step.hold': {'1e-300': 1e-300, '1e9': 1e9, 'zero': 0.0, 'nan': NAN, 'a mapping': {'a': 1}},
        'experiments.step.settle': {'1e300': 1e300, 'negative': -1.0},
        'experiments.step.amplitude': {'1e300': [1e300] * 6, 'five': [0.001] * 5, 'strings': ['a'] * 6},
        'experiments.drag.levels': {'empty': [], '1e300': [1e300], 'ten thousand': [0.1] * 10_000},
        'experiments.drag.average': {'1e-300': 1e-300, '1e9': 1e9},
        'experiments.calibrate.full_scale': {'zeros': [0.0] * 6, '1e300': [1e300] * 6},
        'experiments.calibrate.fit_loads': {'1e9': 10**9, 'zero': 0, 'float': 1.5, 'string': '30'},
        'experiments.calibrate.pitch_deg': {'1e300': [1e300], 'empty': [], 'ninety': [90.0, 0.0]},
        'plant.substeps': {'1e6': 10**6, 'zero': 0, 'float': 2.5, 'bool': True},
        'plant.equilibrium': {'1e300': [1e300, 0, 0, 0, 0, 0], 'short': [0.0], 'two metres': [2.0, 0, 0, 0, 0, 0]},
        'plant.test_section.x': {'reversed': [0.2, -0.2], '1e300': [-1e300, 1e300], 'one': [0.2]},
        'plant.body.radius': {'zero': 0.0, '1e300': 1e300},
        'plant.model': {'unknown': 'quantum', 'number': 1},
        'plant.rig_file': {'number': 5, 'list': ['a']},
        'plant.stop_on_touchdown': {'string': 'yes please', 'number': 1},
        'control.gains': {'1e300 gains': {'kp': [1e300] * 6, 'kd': [1.0] * 6}, 'only kp': {'kp': [1.0] * 6},
                          'a list': [1, 2]},
        'control.operating_range': {'1e300': [1e300] * 6, 'negative': [-0.01] * 6},
        'control': {'null': None, 'a list': [1, 2], 'a number': 5},
        'plant': {'null': None, 'a string': 'linear'},
        'experiments': {'null': None},
        'experiments.step': {'a list': [1.0]},
        'sensor.noise_std': {'1e300': [1e300] * 6, 'nan': [NAN] * 6},
    }
    cases = []
    for dotted, values in keys.items():
        for name, value in values.items():
            doc: dict = {}
            node = doc
            parts = dotted.split('.')
            for part in parts[:-1]:
                node = node.setdefault(part, {})
            node[parts[-1]] = value
            cases.append((f'{dotted} {name}', _dump(doc)))
    textual = {
        'duplicate key': 'amplifier:\n  limit: 40.0\n  limit: 0.001\n',
        'unknown key': 'control:\n  rat: 1000.0\n',
        'unknown section': 'controller: {rate: 1.0}\n',
        'top level list': '- control\n',
        'alias bomb': f'control:\n  gains: {_bomb()}\n',
        'alias bomb in a list': f'experiments:\n  drag:\n    levels: {_bomb()}\n',
        'alias': 'control: &c {rate: 1000.0}\nsensor: *c\n',
        'deep nesting': 'control: ' + '[' * 3000 + ']' * 3000 + '\n',
        'binary': '\x00\x01\x02',
        'python tag': 'control: !!python/name:os.system\n',
        'big file': 'control:\n  rate: 1000.0\n' + '#' * 1_200_000 + '\n',
        'int beyond 4300 digits': 'control:\n  rate: ' + '1' * 5000 + '\n',
    }
    for name, t in textual.items():
        cases.append((name, t.encode()))
    cases.append(('latin-1', 'control:\n  feedforward: "r\xe9sum\xe9"\n'.encode('latin-1')))
    out = []
    for i, (name, data) in enumerate(cases):
        experiment = ('step', 'drag', 'calibrate')[i % 3]
        out.append(Case(f'run config: {name}', 'run_config', ['msbs', 'sim', experiment, '--config', '{d}/sim.yaml'],
                        {'sim.yaml': data}))
    out.append(Case('run config: via MSBS_SIM_CONFIG of msbs launch', 'run_config',
                    ['msbs', 'launch', '--experiment', 'hold', '--duration', '1'],
                    {'sim.yaml': b'amplifier:\n  limit: 1e300\n'}, env={'MSBS_SIM_CONFIG': '{d}/sim.yaml'}))
    out.append(Case('run config: a folder', 'run_config', ['msbs', 'sim', 'step', '--config', '{d}']))
    out.append(Case('run config: good file (control)', 'run_config',
                    ['msbs', 'sim', 'step', '--config', '{d}/sim.yaml', '--duration', '0.8', '--json'],
                    {'sim.yaml': b'control:\n  damping: 0.8\n'}, expect=0))
    return out


# -- ROS parameter files --------------------------------------------------------------------------------------------
def _params_cases() -> list[Case]:
    def section(name: str, body: str) -> str:
        return f'{name}:\n  ros__parameters:\n' + ''.join(f'    {line}\n' for line in body.splitlines())

    texts = {
        'int where a float is declared (limit: 40)': section('amplifier', 'limit: 40'),
        'int for a float under /**': section('/**', 'diagnostics_period: 2'),
        'typo under /**': section('/**', 'diagnostics_perod: 2.0'),
        'typo under /**/plant': section('/**/plant', 'substep: 3'),
        'typo under a node': section('plant', 'substep: 3'),
        'unknown node': section('plantt', 'substeps: 3'),
        'section for another namespace': section('/other/plant', 'substeps: 3'),
        'one-level wildcard at the root': section('/*/plant', 'substeps: 3'),
        'alias under /**': '/**:\n  ros__parameters:\n    diagnostics_period: &p 2.0\n    control_rate: *p\n',
        'mixed list under /**': section('/**', 'initial_pose: [0, 0.0, 0.0, 0.0, 0.0, 0.0]'),
        'integer list for doubles': section('plant', 'initial_pose: [0, 0, 0, 0, 0, 0]'),
        'empty list': section('plant', 'initial_pose: []'),
        'short list': section('plant', 'initial_pose: [0.0, 0.0]'),
        'nested list': section('plant', 'initial_pose: [[0.0], [0.0]]'),
        'ros__parameters a list': 'plant:\n  ros__parameters: [1, 2]\n',
        'ros__parameters a number': 'plant:\n  ros__parameters: 5\n',
        'ros__parameters null': 'plant:\n  ros__parameters:\n',
        'node a number': 'plant: 5\n',
        'node a list': 'plant: [1]\n',
        'top level list': '- plant\n',
        'top level scalar': 'plant\n',
        'empty file': '',
        'empty value': section('plant', 'substeps:'),
        'double for an int': section('plant', 'substeps: 3.0'),
        'out of range': section('amplifier', 'limit: 0.0001'),
        'out of range under /**/node': section('/**/amplifier', 'limit: 1.0e9'),
        'nan': section('amplifier', 'limit: .nan'),
        'inf': section('amplifier', 'limit: .inf'),
        'bad choice': section('plant', 'mode: fast'),
        'int for a string': section('/**', 'mode: 1'),
        'quoted number': section('amplifier', 'limit: "40.0"'),
        'seed 2**40': section('laser_sensor', 'seed: 1099511627776'),
        'seed negative': section('laser_sensor', 'seed: -1'),
        'int overflow': section('plant', 'clock_every: 99999999999999999999'),
        'duplicate key': section('amplifier', 'limit: 40.0\nlimit: 0.001'),
        'duplicate section': section('amplifier', 'limit: 40.0') + section('amplifier', 'tau: 0.001'),
        'ros__parameters typo': 'plant:\n  ros__parameterz:\n    substeps: 3\n',
        'namespace beside ros__parameters': 'ns:\n  ros__parameters: {}\n  plant:\n    ros__parameters: {}\n',
        'bad node name': section('pl-ant', 'substeps: 3'),
        'alias bomb': _ALIAS_BOMB,
        'alias bomb in a value': section('/**', f'initial_pose: {_bomb()}'),
        'deep nesting': section('plant', 'initial_pose: ' + '[' * 2000 + ']' * 2000),
        'python tag': section('plant', 'substeps: !!python/object/apply:os.system ["true"]'),
        'big file': section('plant', 'substeps: 3') + '#' * 1_100_000 + '\n',
        'binary': '\xff\xfe\x00',
        'gain design unstable kd negative': section('controller', 'kd: [-1.0, -1.0, -1.0, -1.0, -1.0, -1.0]'),
        'use_sim_time not a bool': section('/**', 'use_sim_time: 1'),
    }
    out = [Case(f'params: {name}', 'params', ['msbs', 'launch', '--experiment', 'hold', '--duration', '1',
                                              '--params', '{d}/params.yaml'], {'params.yaml': t.encode()})
           for name, t in texts.items()]
    for name, t in (('int for a double', section('plant', 'diagnostics_period: 2')),
                    ('alias', texts['alias under /**']), ('empty list', texts['empty list']),
                    ('typo', texts['typo under /**']), ('mixed list', texts['mixed list under /**']),
                    ('ros__parameters a list', texts['ros__parameters a list']),
                    ('remapped name, int for a double', section('/**/plant2', 'substeps: 3.0'))):
        argv = ['msbs', 'run', 'plant', '--ros-args', '-r', '__node:=plant2', '--params-file', '{d}/params.yaml']
        out.append(Case(f'params: msbs run, {name}', 'params', argv, {'params.yaml': t.encode()}))
    good = section('/**/plant2', 'substeps: 3\ndiagnostics_period: 2.0') + section('controller', 'damping: 0.8')
    out.append(Case('params: msbs run, good file (control)', 'params',
                    ['msbs', 'run', 'plant', '--ros-args', '-r', '__node:=plant2', '--params-file', '{d}/params.yaml'],
                    {'params.yaml': good.encode()}, expect='started'))
    out.append(Case('params: launch, good file (control)', 'params',
                    ['msbs', 'launch', '--experiment', 'hold', '--duration', '1', '--params', '{d}/params.yaml'],
                    {'params.yaml': (section('/**', 'diagnostics_period: 2.0') + section('amplifier', 'limit: 30.0')
                                     + section('/**/plant', 'substeps: 3')).encode()}, expect='started'))
    out.append(Case('params: msbs run, missing file', 'params',
                    ['msbs', 'run', 'plant', '--ros-args', '--params-file', '{d}/none.yaml']))
    out.append(Case('params: latin-1', 'params', ['msbs', 'launch', '--params', '{d}/params.yaml'],
                    {'params.yaml': 'plant:\n  ros__parameters:\n    mode: "\xe9"\n'.encode('latin-1')}))
    out.append(Case('params: missing file', 'params', ['msbs', 'launch', '--params', '{d}/none.yaml']))
    out.append(Case('params: a folder', 'params', ['msbs', 'launch', '--params', '{d}']))
    return out


# -- Table 3 files --------------------------------------------------------------------------------------------------
def _table_cases() -> list[Case]:
    good = yaml.safe_load((REPO / 'config' / 'paper_table3.yaml').read_text())
    docs = {'row 1e300': _set(good, ('rows', 'dX'), [1e300, 0, 0, 0, 0, 0]),
            'row nan': _set(good, ('rows', 'dX'), [NAN, 0, 0, 0, 0, 0]),
            'row short': _set(good, ('rows', 'dX'), [1, 2]), 'row missing': _set(good, ('rows', 'dI7'), _DELETE),
            'row strings': _set(good, ('rows', 'dX'), ['a'] * 6), 'rows a list': _set(good, ('rows',), [1]),
            'unknown row': _set(good, ('rows', 'dQ'), [0] * 6), 'huge int': _set(good, ('rows', 'dX'), [HUGE_INT] * 6),
            'top level list': [good]}
    out = [Case(f'table: {name}', 'table', ['msbs', 'identify', '--table', '{d}/t.yaml'], {'t.yaml': _dump(doc)})
           for name, doc in docs.items()]
    out.append(Case('table: alias bomb', 'table', ['msbs', 'identify', '--table', '{d}/t.yaml'],
                    {'t.yaml': (REPO / 'config' / 'paper_table3.yaml').read_text().replace(
                        'dX:   [61.901, 0, 0, 0, -449.999, 0]', f'dX: {_bomb()}').encode()}))
    out.append(Case('table: duplicate row', 'table', ['msbs', 'identify', '--table', '{d}/t.yaml'],
                    {'t.yaml': (REPO / 'config' / 'paper_table3.yaml').read_bytes()
                     + b'  dX:   [61.901, 0, 0, 0, -449.999, 0]\n'}))
    return out


# -- command lines --------------------------------------------------------------------------------------------------
def _cli_cases() -> list[Case]:
    rig = _dump(RIG)
    argvs: dict[str, list[str]] = {}
    for value in ('inf', 'nan', '1e9', '-1', '0', 'abc', '1e400', '3601'):
        argvs[f'sim --duration {value}'] = ['sim', 'step', '--duration', value]
        argvs[f'launch --duration {value}'] = ['launch', '--experiment', 'hold', '--duration', value]
    for value in ('-1', '1099511627776', '1.5', 'x', '99999999999999999999999999999999999999999'):
        argvs[f'sim --seed {value}'] = ['sim', 'step', '--seed', value]
        argvs[f'launch --seed {value}'] = ['launch', '--experiment', 'hold', '--seed', value]
    argvs.update({
        'sim drag --duration too short': ['sim', 'drag', '--duration', '2'],
        'sim calibrate --duration too short': ['sim', 'calibrate', '--duration', '5'],
        'sim --model bogus': ['sim', 'step', '--model', 'bogus'],
        'sim bogus experiment': ['sim', 'hover'],
        'sim --plot in a missing folder': ['sim', 'step', '--plot', '{d}/none/x.png'],
        'sim --plot is a folder': ['sim', 'step', '--plot', '{d}'],
        'sim --plot bad suffix': ['sim', 'step', '--plot', '{d}/x.jpeg2'],
        'sim calibrate --plot': ['sim', 'calibrate', '--plot', '{d}/x.png'],
        'launch --log-level bogus': ['launch', '--experiment', 'hold', '--log-level', 'bogus'],
        'launch --log-level warning': ['launch', '--experiment', 'hold', '--log-level', 'warning'],
        'launch --domain-id 999': ['launch', '--domain-id', '999'],
        'launch --domain-id -1': ['launch', '--domain-id', '-1'],
        'launch --record into an existing folder': ['launch', '--experiment', 'hold', '--record', '{d}'],
        'launch --record onto an existing file': ['launch', '--experiment', 'hold', '--record', '{d}/rig.yaml'],
        'launch --record under a file': ['launch', '--experiment', 'hold', '--record', '{d}/rig.yaml/bag'],
        'launch --result not npz': ['launch', '--experiment', 'hold', '--result', '{d}/r.txt'],
        'launch --result a folder': ['launch', '--experiment', 'hold', '--result', '{d}'],
        'launch --result in a missing folder': ['launch', '--experiment', 'hold', '--result', '{d}/no/r.npz'],
        'launch --mode bogus': ['launch', '--mode', 'fast'],
        'launch --rig bogus': ['launch', '--rig', 'cardboard'],
        'launch --controller bogus': ['launch', '--controller', 'bogus'],
        'launch --experiment bogus': ['launch', '--experiment', 'hover'],
        'launch --linger inf': ['launch', '--linger', 'inf'],
        'launch --grace nan': ['launch', '--grace', 'nan'],
        'launch --linger negative': ['launch', '--linger', '-1'],
        'field --at nan': ['field', '--at', 'nan', '0', '0'],
        'field --at inf': ['field', '--at', '0', 'inf', '0'],
        'field --at 1e300': ['field', '--at', '0', '0', '1e300'],
        'field --at two values': ['field', '--at', '0', '0'],
        'field --at a magnet loop': ['field', '--config', '{d}/rig.yaml', '--at', '0.05', '0', '0.212912313'],
        'field --current-of nan': ['field', '--at', '0', '0', '0', '--current-of', 'coil0', 'nan'],
        'field --current-of 1e9': ['field', '--at', '0', '0', '0', '--current-of', 'coil0', '1e9'],
        'field --current-of abc': ['field', '--at', '0', '0', '0', '--current-of', 'coil0', 'abc'],
        'field --current-of unknown coil': ['field', '--at', '0', '0', '0', '--current-of', 'coil9', '1'],
        'identify --equilibrium-z nan': ['identify', '--equilibrium-z', 'nan'],
        'identify --equilibrium-z 1e300': ['identify', '--equilibrium-z', '1e300'],
        'identify -o existing': ['identify', '-o', '{d}/rig.yaml'],
        'identify -o missing folder': ['identify', '-o', '{d}/none/rig.yaml'],
        'identify --free bogus': ['identify', '--free', 'bogus'],
        'model --config missing': ['model', '--config', '{d}/none.yaml'],
        'bare msbs': [],
        'unknown command': ['hover'],
        'run unknown node': ['run', 'teleporter'],
        'run -p run_id of digits': ['run', 'plant', '--ros-args', '-p', 'run_id:=12345'],
        'run -p run_id a double': ['run', 'plant', '--ros-args', '-p', 'run_id:=12e4'],
        'run -p run_id a bool': ['run', 'amplifier', '--ros-args', '-p', 'run_id:=true'],
        'run -p run_id hex': ['run', 'experiment_driver', '--ros-args', '-p', 'run_id:=0x1F'],
        'run -p int for a double': ['run', 'plant', '--ros-args', '-p', 'rtf:=1'],
        'run -p bool of digits': ['run', 'plant', '--ros-args', '-p', 'wait_for_driver:=7'],
        'launch --run-id empty': ['launch', '--experiment', 'hold', '--run-id', ''],
        'launch --run-id with a space': ['launch', '--experiment', 'hold', '--run-id', 'a b'],
        'launch --run-id quoted': ['launch', '--experiment', 'hold', '--run-id', "'x'"],
    })
    out = [Case(f'cli: {name}', 'cli', ['msbs', *argv], {'rig.yaml': rig}) for name, argv in argvs.items()]
    out.append(Case('cli: field good (control)', 'cli', ['msbs', 'field', '--at', '0', '0', '0.01'], expect=0))
    return out


def corpus() -> list[Case]:
    """Every case, in a fixed order (the names are unique)."""
    cases = [*_rig_cases(), *_config_cases(), *_params_cases(), *_table_cases(), *_cli_cases()]
    names = [c.name for c in cases]
    assert len(set(names)) == len(names), [n for n in names if names.count(n) > 1]
    return cases


# -- running a case -------------------------------------------------------------------------------------------------
class WouldStart(Exception):
    """``msbs launch`` got as far as building its Supervisor: a node would have started."""


class _NoNodes:
    """Stands in for ``importlib`` in msbs_ros.launch.cli: importing a node module means a node would start."""

    @staticmethod
    def import_module(name: str):
        raise WouldStart(name)


def _prepare(case: Case, folder: Path) -> tuple[list[str], dict[str, str], list[Path]]:
    folder.mkdir(parents=True, exist_ok=True)
    for name, data in case.files.items():
        (folder / name).write_bytes(data)
    if 'symlink loop' in case.name:
        (folder / 'loop.yaml').symlink_to(folder / 'loop.yaml')
    d = str(folder)
    argv = [a.replace('{d}', d) for a in case.argv[1:]]
    env = {k: v.replace('{d}', d) for k, v in case.env.items()}
    watched = [folder / n for n in case.files] + [Path(p.replace('{d}', d)) for p in case.inputs]
    watched += [REPO / 'config' / n for n in ('paper_rig.yaml', 'sim.yaml', 'paper_table3.yaml')]
    return argv, env, watched


def _snapshot(paths: list[Path]) -> dict[str, tuple[str, int]]:
    out = {}
    for p in paths:
        if p.is_file():
            out[str(p)] = (hashlib.sha256(p.read_bytes()).hexdigest(), p.stat().st_mtime_ns)
    return out


def run_case(case: Case, folder: Path) -> Outcome:
    """Run one case in this process (``msbs_ros.cli.main``), stdout/stderr captured, no node ever started."""
    from msbs_ros.launch import supervisor

    from msbs_ros import cli

    argv, env, watched = _prepare(case, folder)
    before = _snapshot(watched)
    out, err = io.StringIO(), io.StringIO()
    saved_env = {k: os.environ.get(k) for k in env}
    saved_init = supervisor.Supervisor.__init__

    def refuse(*_a: Any, **_k: Any) -> None:
        raise WouldStart()
    supervisor.Supervisor.__init__ = refuse  # type: ignore[method-assign]
    from msbs_ros.launch import cli as launch_cli

    saved_importlib = launch_cli.importlib
    launch_cli.importlib = _NoNodes()  # `msbs run` past its checks would import and start the node
    os.environ.update(env)
    detail = ''
    t0 = time.perf_counter()
    try:
        with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err), warnings.catch_warnings():
            warnings.simplefilter('ignore')
            try:
                code: Any = cli.main(argv)
            except SystemExit as exc:
                code = exc.code if isinstance(exc.code, int) else (0 if exc.code is None else 1)
                if isinstance(exc.code, str):
                    print(exc.code, file=err)
            except WouldStart:
                code = 'started'
            except BaseException:  # what the real command would print as a traceback
                code = 'traceback'
                detail = traceback.format_exc()
                print(detail, file=err)
    finally:
        seconds = time.perf_counter() - t0
        supervisor.Supervisor.__init__ = saved_init  # type: ignore[method-assign]
        launch_cli.importlib = saved_importlib
        for k, v in saved_env.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v
    after = _snapshot(watched)
    changed = sorted(k for k in before if after.get(k) != before[k])
    return Outcome(code, out.getvalue(), err.getvalue(), seconds, changed, detail)


def warm_up() -> None:
    """Import what every case imports, once, so forked children start from it (no work a case measures)."""
    from msbs_core.cli.main import build_parser
    from msbs_ros.cli import ROS_COMMANDS

    build_parser(ROS_COMMANDS)
    import rclpy  # noqa: F401
    from msbs_ros.launch import graph, supervisor  # noqa: F401
    try:
        graph.parameter_specs()
    except Exception:  # an older checkout may lack it
        pass


def run_isolated(case: Case, folder: Path, timeout: float = 10.0, memory: int = 3 * 2**30) -> Outcome:
    """``run_case`` in a forked child with a wall-clock timeout ('hang') and an address-space limit."""
    import multiprocessing
    import resource

    ctx = multiprocessing.get_context('fork')
    receive, send = ctx.Pipe(duplex=False)

    def child() -> None:
        resource.setrlimit(resource.RLIMIT_AS, (memory, memory))
        try:
            send.send(run_case(case, folder))
        except BaseException as exc:  # e.g. MemoryError while pickling
            send.send(Outcome('traceback', '', repr(exc)[:300], math.nan, [], repr(exc)[:300]))
    proc = ctx.Process(target=child)
    t0 = time.perf_counter()
    proc.start()
    send.close()
    got = receive.poll(timeout)
    if got:
        try:
            outcome = receive.recv()
        except EOFError:
            outcome = Outcome('killed', '', '', time.perf_counter() - t0, [])
    proc.join(0.5 if got else 0)
    if proc.is_alive():
        proc.kill()
        proc.join()
        if not got:
            return Outcome('hang', '', '', time.perf_counter() - t0, [])
    if not got:
        return Outcome('killed', '', f'exit {proc.exitcode}', time.perf_counter() - t0, [])
    return outcome
