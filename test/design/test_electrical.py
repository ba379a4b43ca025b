"""Coil electrical data: L by Lyle's filaments vs Stefan's closed form, M vs the flux of the loop field, R, the
rig file's keys, and the amplifier's supply-voltage limit (V = L di/dt + R i; no limit = today's amplifier)."""
from __future__ import annotations

import math

import numpy as np
import pytest
import yaml
from msbs_core.components.amplifier import Amplifier, coil_voltages
from msbs_core.errors import ConfigError
from msbs_core.paths import default_rig_file
from msbs_core.physics.loop_field import loop_field
from msbs_core.rig.electrical import (
    coil_inductance,
    mutual_inductance,
    stefan_inductance,
    wire_resistance,
)
from msbs_core.rig.rig_file import parse_rig
from msbs_core.units import MU0


@pytest.mark.parametrize(('a', 'side'), [(0.08, 0.02), (0.05, 0.01), (0.2, 0.03)])
def test_inductance_of_a_square_section_coil_matches_stefan(a, side):
    # Stefan's formula is good to about (side/a)^4; the filament sum to 1/n^4 after extrapolation
    assert coil_inductance(a, side, side, 255.0) == pytest.approx(stefan_inductance(a, side, side, 255.0), rel=2e-5)


def test_paper_coil_inductance_figure():
    assert coil_inductance(0.08, 0.02, 0.02, 255.0) == pytest.approx(14.918e-3, rel=1e-4)


def test_mutual_inductance_equals_the_flux_of_the_loop_field():
    a, b, z = 0.08, 0.05, 0.03
    # flux of loop a (1 A) through the disc of loop b: midpoint rule in r with Richardson, from the project's field
    def flux(n):
        r = (np.arange(n) + 0.5) / n * b
        pts = np.column_stack([r, np.zeros(n), np.full(n, z)])
        bz = loop_field(pts, np.zeros((1, 3)), np.array([[0.0, 0.0, 1.0]]), np.array([a]), np.array([1.0]))[:, 2]
        return float(np.sum(bz * 2 * math.pi * r) * b / n)
    phi = (4 * flux(4000) - flux(2000)) / 3
    assert mutual_inductance(a, b, z) == pytest.approx(phi, rel=1e-7)


def test_thin_ring_limit():
    a, d = 0.1, 1e-3  # a thin square section: the filament sum tends to mu0 a (ln(8a/g) - 2), g = 0.447 d
    assert coil_inductance(a, d, d, 1.0) == pytest.approx(MU0 * a * (math.log(8 * a / (0.44705 * d)) - 2), rel=1e-4)


def test_resistance_of_a_copper_winding():
    # 255 turns x 2 pi 80 mm = 128.2 m of 1.2 mm copper: 1.724e-8 * 128.2 / 1.131e-6 = 1.954 ohm
    assert wire_resistance(0.08, 255, 1.2e-3, 'copper') == pytest.approx(1.9540, rel=1e-4)


def _doc(**em):
    doc = yaml.safe_load(default_rig_file().read_text())
    doc['rig']['electromagnets'].update(em)
    return doc


def test_paper_rig_file_states_r_and_l():
    spec = parse_rig(_doc(), 'paper')
    c = spec.coils[0]
    assert c.resistance == pytest.approx(1.954, rel=1e-3) and c.inductance == pytest.approx(14.918e-3, rel=1e-4)
    assert c.supply_voltage is None and 'ASSUMPTION' in default_rig_file().read_text()


def test_given_values_win_and_units_convert():
    spec = parse_rig(_doc(resistance='2.5 ohm', inductance='12 mH', supply_voltage='150 V'), 'x')
    c = spec.coils[5]
    assert (c.resistance, c.inductance, c.supply_voltage) == (2.5, pytest.approx(0.012), 150.0)


@pytest.mark.parametrize(('em', 'key', 'text'), [
    ({'wire_diameter': '1.5 mm'}, 'wire_diameter', 'need 574 mm^2'),
    ({'wire_material': 'gold'}, 'wire_material', 'one of aluminium, copper'),
    ({'winding_height': None}, 'winding_height', 'missing'),
    ({'supply_voltage': '100 A'}, 'supply_voltage', "unit 'A' is a current"),
])
def test_bad_electrical_data_is_named(em, key, text):
    doc = _doc(**em)
    if em.get('winding_height', 1) is None:
        doc['rig']['electromagnets'].pop('winding_height')
    with pytest.raises(ConfigError, match=key) as err:
        parse_rig(doc, 'x')
    assert text in str(err.value)


def test_voltage_limit_without_r_and_l_is_refused():
    doc = _doc(supply_voltage=100)
    for k in ('wire_diameter', 'winding_width', 'winding_height'):
        doc['rig']['electromagnets'].pop(k)
    with pytest.raises(ConfigError, match='supply_voltage: a voltage limit needs'):
        parse_rig(doc, 'x')


def _run(amp, commands):
    return np.array([amp.step_list(list(c)) for c in commands])


def test_amplifier_without_voltage_limit_is_unchanged():
    rng = np.random.default_rng(1)
    cmds = rng.uniform(-30, 30, size=(200, 8))
    a, b = Amplifier(1e-3, 1e-3, 1e-3, 20.0), Amplifier(1e-3, 1e-3, 1e-3, 20.0, 8, None, [2.0] * 8, [0.01] * 8)
    ref = []
    i = np.zeros(8)
    line = [np.zeros(8)]
    for c in cmds:  # the documented recurrence, written out here
        line.append(c)
        u = np.clip(line.pop(0), -20, 20)
        i = math.exp(-1) * i + (1 - math.exp(-1)) * u
        ref.append(i.copy())
    np.testing.assert_array_equal(_run(a, cmds), _run(b, cmds))
    np.testing.assert_allclose(_run(Amplifier(1e-3, 1e-3, 1e-3, 20.0), cmds), np.array(ref), rtol=1e-14, atol=1e-14)


def test_voltage_limit_bounds_the_slew_by_l_di_dt_plus_r_i():
    r, ell, v, dt = 2.0, 0.015, 60.0, 1e-3
    amp = Amplifier(dt, 0.0, 0.0, 20.0, 2, v, [r, r], [ell, ell])
    cmds = np.array([[20.0, -20.0]] * 40 + [[0.0, 5.0]] * 40)
    i = _run(amp, cmds)
    volts = coil_voltages(i, dt, [r, r], [ell, ell])
    assert np.abs(volts).max() <= v * (1 + 1e-12)
    # the first periods slew at full voltage: the exact RL response to 60 V from 0 A
    t = dt * np.arange(1, 6)
    np.testing.assert_allclose(i[:5, 0], v / r * (1 - np.exp(-t * r / ell)), rtol=1e-12)
    # 20 A needs 40 V of the 60 V steadily: reached and held
    assert i[39, 0] == pytest.approx(20.0) and volts[39, 0] == pytest.approx(40.0)
    # unlimited demand against it: the current would jump (tau = 0), the voltage limit makes it a ramp
    assert np.all(np.diff(i[:8, 0]) > 0) and i[0, 0] < 4.0 and i[8, 0] == 20.0
