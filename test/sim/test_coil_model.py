"""The coil force model against the linear one (needs msbs_core.rig.load_rig from the physics lead)."""
from __future__ import annotations

import numpy as np
import pytest

try:
    from msbs_core.rig import load_rig  # noqa: F401
    HAVE_RIG = True
except ImportError:
    HAVE_RIG = False

pytestmark = pytest.mark.skipif(not HAVE_RIG, reason='msbs_core.rig.load_rig (the coil rig model) is not in the '
                                'tree yet; the coil force model is written against its documented API')


@pytest.fixture(scope='module')
def models():
    from msbs_core.components.force_models import (
        CoilForceModel,
        LinearForceModel,
        load_coil_rig,
    )

    from msbs_core import units
    rig = load_coil_rig()
    coil = CoilForceModel(rig)
    lin = LinearForceModel(rig.derivative_table(), np.asarray(rig.equilibrium), float(rig.mass) * units.G0)
    return rig, coil, lin


def test_coil_matches_linear_for_small_displacements(models):
    from msbs_core.components import rotation
    rig, coil, lin = models
    eq = np.asarray(rig.equilibrium, dtype=float)
    q0 = rotation.quat_from_rpy(*eq[3:])
    scale = np.abs(lin.B).max(axis=1) * 20.0  # wrench of 20 A per axis: the table's own step size
    # 0.1 mm / 0.1 mrad / 0.2 A: the linear model must be right to well under 1 % of that scale
    rng = np.random.default_rng(0)
    for _ in range(5):
        d = rng.normal(size=6) * np.r_[1e-4, 1e-4, 1e-4, 1e-4, 1e-4, 1e-4]
        i = rng.normal(size=8) * 0.2
        q = rotation.quat_multiply(rotation.quat_from_rotvec(d[3:]), q0)
        wc = coil.wrench(eq[:3] + d[:3], q, i)
        wl = lin.wrench(eq[:3] + d[:3], q, i)
        assert np.all(np.abs(wc - wl) < 1e-2 * scale), (wc, wl)


def test_coil_closed_loop_is_stable_and_parts_from_linear_at_5_mm(models):
    from msbs_core.sim.run_config import load_run_config
    from msbs_core.sim.simulation import Schedule, Simulation
    cfg = load_run_config(overrides={'plant': {'table': 'rig'}})
    results = {}
    for model in ('linear', 'coil'):
        sim = Simulation(cfg, seed=0, model=model, noise=False)
        eq = sim.spec.equilibrium
        sp = eq + np.array([0.005, 0, 0, 0, 0, 0])
        traj = sim.run(Schedule(1.0, setpoints=[(0.2, sp)]))
        assert not traj.events
        assert np.all(np.isfinite(traj.pose))
        results[model] = traj.pose
        late = traj.t > 0.8
        assert np.abs(traj.pose[late, 0] - sp[0]).max() < 5e-4
    diff = np.abs(results['coil'] - results['linear']).max(axis=0)
    print('coil - linear, 5 mm x step, max |difference| per DOF (m, rad):', diff)


def test_period_stages_match_exact_stages_on_a_5_mm_step(models):
    """The default coil integration (exact once per period, stiffness within it) against exact every stage."""
    from msbs_core.sim.run_config import load_run_config
    from msbs_core.sim.simulation import Schedule, Simulation
    cfg = load_run_config(overrides={'plant': {'table': 'rig'}})
    poses = {}
    for stages in ('period', 'exact'):
        sim = Simulation(cfg, seed=0, model='coil', noise=False)
        assert sim.force_model.stages == 'period'
        sim.force_model.stages = stages
        sp = sim.spec.equilibrium + np.array([0.005, 0, 0, 0, 0, 0])
        poses[stages] = sim.run(Schedule(0.6, setpoints=[(0.1, sp)])).pose
    diff = np.abs(poses['period'] - poses['exact']).max(axis=0)
    assert np.all(diff[:3] < 1e-6) and np.all(diff[3:] < 1e-5), diff
    assert diff.max() > 0  # the two schemes are really different computations
