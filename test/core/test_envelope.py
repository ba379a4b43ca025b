"""The operating range: where the model counts as lost without a touchdown (rig file key and the check)."""
from __future__ import annotations

import math

import numpy as np
import pytest
import yaml
from msbs_core.components.envelope import OperatingRange
from msbs_core.errors import ConfigError
from msbs_core.paths import default_rig_file
from msbs_core.rig.rig_file import DEFAULT_ATTITUDE, DEFAULT_POSITION, load_rig_spec, parse_rig

CENTRE = np.array([0.0, 0.0, -0.04, 0.0, 0.0, 0.0])
HALF = np.array([0.03] * 3 + [math.radians(30)] * 3)


def test_inside_is_none_and_the_first_coordinate_outside_is_named():
    env = OperatingRange(CENTRE, HALF)
    assert env.check(0.1, CENTRE) is None
    assert env.check(0.1, CENTRE + HALF) is None  # on the boundary: still inside
    ex = env.check(2.5, [0.0, 0.0, -0.04, math.radians(63.0), 0.0, 0.0])
    assert (ex.dof, ex.t) == (3, 2.5) and ex.limit == pytest.approx(math.radians(30))
    assert ex.describe() == 'roll = 63.0 deg, beyond 0.0 +- 30.0 deg (operating range) at t = 2.500 s'
    ex = env.check(0.0, [0.0, 0.0, -0.0705, 0.0, 0.0, 0.0])
    assert ex.describe().startswith('z = -70.5 mm, beyond -40.0 +- 30.0 mm')
    assert env.check(0.0, [0.0, float('nan'), -0.04, 0.0, 0.0, 0.0]).dof == 1


def test_the_rig_file_gives_it_in_units_with_defaults():
    assert np.allclose(load_rig_spec(default_rig_file()).operating_range, HALF)
    doc = yaml.safe_load(default_rig_file().read_text())
    del doc['rig']['model']['operating_range']
    assert np.allclose(parse_rig(doc).operating_range, [DEFAULT_POSITION] * 3 + [DEFAULT_ATTITUDE] * 3)
    doc['rig']['model']['operating_range'] = {'attitude': ['0.5 rad', '20 deg', 0.1]}
    assert np.allclose(parse_rig(doc).operating_range[3:], [0.5, math.radians(20), 0.1])


@pytest.mark.parametrize('value,match', [
    ({'attitude': ['40 mm', 0.1, 0.1]}, "unit 'mm' is a length"),
    ({'attitude': [4.0, 0.1, 0.1]}, 'out of range'),
    ({'position': [0.0, 0.1, 0.1]}, 'out of range'),
    ({'position': [0.1, 0.1]}, 'a list of 3 numbers'),
    ({'size': 1}, 'size'),
])
def test_bad_ranges_are_refused_naming_the_key(value, match):
    doc = yaml.safe_load(default_rig_file().read_text())
    doc['rig']['model']['operating_range'] = value
    with pytest.raises(ConfigError, match=match) as err:
        parse_rig(doc)
    assert 'rig.model.operating_range' in str(err.value)
