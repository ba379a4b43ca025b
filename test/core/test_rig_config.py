"""Bad rig files stop with one line naming the file, the key and what was expected (exit code 2)."""
from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest
import yaml
from msbs_core.errors import ConfigError
from msbs_core.paths import default_rig_file
from msbs_core.rig import load_rig
from msbs_core.rig.rig_file import load_rig_spec

GOOD = yaml.safe_load(default_rig_file().read_text())


def _write(tmp_path: Path, mutate) -> Path:
    doc = yaml.safe_load(default_rig_file().read_text())
    mutate(doc)
    p = tmp_path / 'rig.yaml'
    p.write_text(yaml.safe_dump(doc))
    return p


CASES = {
    'missing key': (lambda d: d['rig']['model'].pop('mass'), 'rig.model.mass', 'missing'),
    'mistyped key': (lambda d: d['rig']['electromagnets'].__setitem__('turn', 255), 'rig.electromagnets.turn',
                     "did you mean 'turns'"),
    'negative turns': (lambda d: d['rig']['electromagnets'].__setitem__('turns', -255), 'rig.electromagnets.turns',
                       'an integer in [1, 1000000]'),
    'non-numeric': (lambda d: d['rig']['model']['magnets'][0].__setitem__('remanence', 'strong'),
                    'rig.model.magnets[0].remanence', 'not a number'),
    'unit mismatch': (lambda d: d['rig']['electromagnets'].__setitem__('radius', '20 A'), 'rig.electromagnets.radius',
                      "unit 'A' is a current"),
    'bad vector': (lambda d: d['rig']['electromagnets']['coils'][2].__setitem__('center', [0, 1]),
                   'rig.electromagnets.coils[2].center', 'list of 3 numbers'),
    'zero axis': (lambda d: d['rig']['permanent_magnets'][0].__setitem__('axis', [0, 0, 0]),
                  'rig.permanent_magnets[0].axis', 'zero vector'),
}


@pytest.mark.parametrize('case', sorted(CASES))
def test_bad_rig_file_names_file_key_and_expectation(tmp_path, case):
    mutate, key, text = CASES[case]
    path = _write(tmp_path, mutate)
    with pytest.raises(ConfigError) as err:
        load_rig_spec(path)
    message = str(err.value)
    assert str(path) in message and key in message and text in message, message
    assert '\n' not in message


def test_cli_gives_one_line_and_exit_code_2(tmp_path):
    path = _write(tmp_path, CASES['unit mismatch'][0])
    exe = Path(sys.executable).parent / 'msbs'
    run = subprocess.run([str(exe), 'model', '--config', str(path)], capture_output=True, text=True, timeout=60)
    assert run.returncode == 2
    lines = run.stderr.strip().splitlines()
    assert len(lines) == 1 and 'rig.electromagnets.radius' in lines[0] and 'Traceback' not in run.stderr


def test_missing_and_invalid_files(tmp_path):
    with pytest.raises(ConfigError, match='no such file'):
        load_rig_spec(tmp_path / 'nope.yaml')
    bad = tmp_path / 'bad.yaml'
    bad.write_text('rig: [unclosed\n')
    with pytest.raises(ConfigError, match='not valid YAML'):
        load_rig_spec(bad)


def test_units_are_converted(tmp_path):
    def mutate(d):
        d['rig']['electromagnets']['radius'] = '8 cm'
        d['rig']['model']['mass'] = 0.88647
    spec = load_rig_spec(_write(tmp_path, mutate))
    assert spec.coils[0].radius == pytest.approx(0.08)
    assert spec.mass == pytest.approx(0.88647)
    assert spec.inertia[0, 0] == pytest.approx(335569.75e-9)


def test_stacked_magnet_model_moves_the_equilibrium(tmp_path):
    """The higher-fidelity magnet model is selectable; it shows what the one-loop assumption costs."""
    spec_path = _write(tmp_path, lambda d: d['rig'].__setitem__('magnet_model', 'stacked'))
    stacked = load_rig(spec_path)
    one = load_rig()
    w_stacked = stacked.wrench_pose6(one.equilibrium, stacked.max_current * 0)
    w_one = one.wrench_pose6(one.equilibrium, one.max_current * 0)
    # the one-loop large magnets carry half the dipole moment of the real rings: the stacked model lifts more
    assert w_stacked[2] > 1.2 * w_one[2]
