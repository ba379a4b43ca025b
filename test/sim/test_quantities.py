"""One source per physical quantity: the rig file's current limit, test section, gravity and model reach every
component through the builders (docs/quantities.md)."""
from __future__ import annotations

import numpy as np
import pytest
import yaml
from msbs_core.paths import default_rig_file
from msbs_core.rig import paper
from msbs_core.sim.builders import (
    build_amplifier,
    build_controller,
    build_plant,
    config_value,
    current_limit,
    model_spec,
    rig_spec,
)
from msbs_core.sim.run_config import load_run_config
from msbs_core.sim.simulation import Simulation


def _rig_copy(tmp_path, **electromagnets):
    doc = yaml.safe_load(default_rig_file().read_text())
    doc['rig']['electromagnets'].update(electromagnets)
    doc['rig']['test_section'] = {'half_width_y': 0.15, 'half_height_z': 0.1, 'half_length_x': 0.25}
    path = tmp_path / 'rig.yaml'
    path.write_text(yaml.safe_dump(doc))
    return str(path)


def test_current_limit_is_the_rig_files_unless_overridden(tmp_path):
    shipped = load_run_config()
    assert current_limit(shipped) == 20.0 == rig_spec(shipped).coils[0].max_current
    cfg = load_run_config(overrides={'plant': {'rig_file': _rig_copy(tmp_path, max_current='12.5 A')}})
    sim = Simulation(cfg)
    assert sim.allocator.limit == sim.amplifier.limit == current_limit(cfg) == config_value(cfg, 'amplifier.limit')
    assert sim.allocator.limit == 12.5
    over = load_run_config(overrides={'amplifier': {'limit': 7.0}})
    assert build_amplifier(over).limit == build_controller(over).allocator.limit == 7.0


def test_test_section_gravity_and_model_come_from_the_rig_file(tmp_path):
    cfg = load_run_config(overrides={'plant': {'rig_file': _rig_copy(tmp_path)}})
    plant = build_plant(cfg)
    np.testing.assert_array_equal(plant.bounds, [[-0.25, 0.25], [-0.15, 0.15], [-0.1, 0.1]])
    spec, rig = model_spec(cfg), rig_spec(cfg)
    assert spec.mass == rig.mass and plant.gravity == rig.gravity
    np.testing.assert_array_equal(spec.inertia, rig.inertia)


def test_shipped_rig_file_carries_the_papers_numbers():
    cfg = load_run_config()
    spec, rig = model_spec(cfg), rig_spec(cfg)
    assert spec.mass == paper.MODEL_MASS  # Table 1
    np.testing.assert_array_equal(spec.inertia, paper.MODEL_INERTIA)
    assert spec.equilibrium[2] == -paper.EQUILIBRIUM_DEPTH  # Sec. 3.3
    # Sec. 3.2's 33 cm x 40 cm section: 40 cm wide (y), 33 cm high (z), with the coils (z = +-185 mm) outside
    bounds = build_plant(cfg).bounds
    assert bounds[1, 1] == pytest.approx(0.200) and bounds[2, 1] == pytest.approx(0.165)
    assert all(abs(c.center[2]) > bounds[2, 1] for c in rig.coils)


def test_initial_pose_is_not_the_equilibrium(tmp_path):
    start = [0.0, 0.0, -0.038, 0.0, 0.0, 0.0]
    cfg = load_run_config(overrides={'plant': {'initial_pose': start}})
    assert build_plant(cfg).pose6().tolist() == pytest.approx(start)
    assert model_spec(cfg).equilibrium[2] == -paper.EQUILIBRIUM_DEPTH  # the linearisation point stays
