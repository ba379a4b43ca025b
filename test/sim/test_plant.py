"""Plant: generated RK4 code vs the numpy reference, exactness against the linear ODE, touchdown events."""
from __future__ import annotations

import numpy as np
import pytest
from msbs_core.components import rotation
from msbs_core.components.force_models import LinearForceModel
from msbs_core.components.plant import Plant
from msbs_core.errors import InputError
from msbs_core.rig.paper import MODEL_INERTIA, MODEL_MASS, load_table3
from scipy.linalg import expm

from msbs_core import units

EQ = np.array([0.0, 0.0, -0.040, 0.0, 0.0, 0.0])
TABLE = load_table3()
DT = 1e-3


def make_plant(substeps: int = 2, eq: np.ndarray = EQ, **kw) -> Plant:
    fm = LinearForceModel(TABLE, eq, MODEL_MASS * units.G0)
    return Plant(fm, MODEL_MASS, MODEL_INERTIA, substeps=substeps, equilibrium=eq, **kw)


def linear_ode() -> tuple[np.ndarray, np.ndarray]:
    """x = [dpose (6), rates (6)]: x' = A x + G u with u the wrench (6) from currents + external loads."""
    M6 = np.concatenate([[MODEL_MASS] * 3, np.diag(MODEL_INERTIA)])
    A = np.zeros((12, 12))
    A[:6, 6:] = np.eye(6)
    A[6:, :6] = TABLE.stiffness / M6[:, None]
    G = np.zeros((12, 6))
    G[6:] = np.diag(1.0 / M6)
    return A, G


def exact(x0: np.ndarray, u: np.ndarray, t: float) -> np.ndarray:
    """expm of the augmented system [x; u] (constant input)."""
    A, G = linear_ode()
    Z = np.zeros((18, 18))
    Z[:12, :12] = A
    Z[:12, 12:] = G
    return (expm(Z * t) @ np.concatenate([x0, u]))[:12]


def plant_linear_state(p: Plant) -> np.ndarray:
    s = p.state
    return np.concatenate([s.position - EQ[:3], rotation.rotvec_from_quat(s.quaternion), s.velocity,
                           s.angular_velocity])


def run_open_loop(x0: np.ndarray, currents: np.ndarray, ext: np.ndarray, duration: float,
                  substeps: int = 3) -> tuple[np.ndarray, np.ndarray]:
    p = make_plant(substeps)
    pose = EQ + x0[:6]
    q = rotation.quat_from_rotvec(x0[3:6])
    p.set_state(pose[:3], q, x0[6:9], x0[9:12])
    p.set_external_wrench(ext, 0.0)
    out = []
    for _ in range(round(duration / DT)):
        p.step(DT, currents)
        out.append(plant_linear_state(p))
    u = TABLE.current_gain @ currents + ext
    ref = [exact(x0, u, (k + 1) * DT) for k in range(len(out))]
    return np.array(out), np.array(ref)


def test_generated_derivative_matches_numpy_reference():
    rng = np.random.default_rng(1)
    p = make_plant()
    rk4 = p.integrator()
    for _ in range(20):
        pos = EQ[:3] + rng.normal(scale=0.005, size=3)
        q = rotation.quat_from_rotvec(rng.normal(scale=0.2, size=3))
        v, w = rng.normal(size=3), rng.normal(scale=3.0, size=3)
        i, ext = rng.normal(scale=10, size=8), rng.normal(size=6)
        x = np.concatenate([pos, q, v, w])
        c = p.force_model.constant_wrench(i) + ext
        c[2] -= p.weight
        got = np.array(rk4(tuple(x), 0.0, 0, tuple(c), None))  # n = 0 steps: returns x itself
        np.testing.assert_array_equal(got, x)
        # one tiny Euler-like check through the generated f: derivative = (rk4(h) - x)/h for h -> 0 is noisy,
        # so compare the full RK4 step against RK4 built on the numpy reference instead
        h = 1e-3
        def f(y, i=i, ext=ext):
            return p.derivative_reference(y, i, ext)
        k1 = f(x)
        k2 = f(x + 0.5 * h * k1)
        k3 = f(x + 0.5 * h * k2)
        k4 = f(x + h * k3)
        ref = x + h / 6 * (k1 + 2 * (k2 + k3) + k4)
        ref[3:7] /= np.linalg.norm(ref[3:7])
        got = np.array(rk4(tuple(x), h, 1, tuple(c), None))
        np.testing.assert_allclose(got, ref, rtol=1e-12, atol=1e-15)


def test_inline_force_code_matches_reference_wrench_with_tilted_equilibrium():
    eq = np.array([0.001, -0.002, -0.039, 0.02, -0.03, 0.05])
    fm = LinearForceModel(TABLE, eq, 8.0)
    rng = np.random.default_rng(2)
    ns: dict = {}
    import math
    src = 'def g(px, py, pz, qx, qy, qz, qw, c0, c1, c2, c3, c4, c5):\n' + ''.join(
        f'    {line}\n' for line in fm.inline_source()) + '    return (fx, fy, fz, mx, my, mz)\n'
    exec(src, {'sqrt': math.sqrt, 'atan2': math.atan2}, ns)  # noqa: S102
    for _ in range(10):
        pos = eq[:3] + rng.normal(scale=0.003, size=3)
        q = rotation.quat_from_rotvec(rng.normal(scale=0.1, size=3))
        i = rng.normal(scale=5, size=8)
        ref = fm.wrench(pos, q, i)
        got = np.array(ns['g'](*pos, *q, *fm.constant_wrench(i)))
        np.testing.assert_allclose(got, ref, rtol=1e-12, atol=1e-13)


def test_floats_at_equilibrium_with_zero_current():
    p = make_plant()
    for _ in range(1000):
        p.step(DT, np.zeros(8))
    np.testing.assert_allclose(p.pose6(), EQ, atol=1e-15)


# The full rigid body is linear only to first order (w x Iw, quaternion kinematics, rotation of the moment into
# the body frame).  Motions that stay in one of Table 3's decoupled blocks rotate about one fixed principal axis,
# where all three nonlinearities vanish identically, so they are *exactly* linear: z alone, yaw alone,
# {x, pitch} and {y, roll}.  These are held to 1e-8 relative over 1 s with 3 RK4 sub-steps per 1 ms period.
# What is left is RK4's truncation error, dominated by the open-loop y-roll mode at 29.8/s, which grows 8.8e12-fold
# in that second: measured 1.21e-8 with 2 sub-steps (the shipped default, chosen for speed: the closed loop does
# not care), 2.4e-9 with 3.
EXACT_CASES = {
    'z': (np.r_[0, 0, 2e-3, 0, 0, 0, 0, 0, 0.01, 0, 0, 0], np.array([0, 0, 0.3, 0, 0, 0])),
    'yaw': (np.r_[0, 0, 0, 0, 0, 1e-3, 0, 0, 0, 0, 0, 0.02], np.array([0, 0, 0, 0, 0, 1e-4])),
    'x_pitch': (np.r_[1e-6, 0, 0, 0, 2e-7, 0, 0, 0, 0, 0, 0, 0], np.array([2e-5, 0, 0, 0, -1e-6, 0])),
    # amplitudes chosen so that the unstable modes (17/s, 16/s) stay below ~1 rad within 1 s (the rotation
    # vector is the principal one, |angle| <= pi)
    'y_roll': (1e-9 * np.r_[0, 1e-6, 0, 3e-7, 0, 0, 0, 1e-5, 0, 0, 0, 0], 1e-9 * np.array([0, 1e-5, 0, 2e-7, 0, 0])),
}


@pytest.mark.parametrize('case', sorted(EXACT_CASES))
def test_decoupled_motion_matches_matrix_exponential(case):
    x0, wrench = EXACT_CASES[case]
    out, ref = run_open_loop(x0, np.zeros(8), wrench, 1.0)
    scale = np.abs(ref).max(axis=0)
    scale[scale == 0] = 1.0
    # relative to the largest value each state reaches; states the motion does not touch must stay exactly 0
    err = np.abs(out - ref).max(axis=0) / scale
    assert err.max() < 1e-8, (case, err)


def test_decoupled_motion_driven_by_currents():
    # pure Fz from the coils: i = B^+ [0, 0, Fz, 0, 0, 0] excites z alone
    i = np.linalg.pinv(TABLE.current_gain) @ np.array([0, 0, 0.5, 0, 0, 0])
    out, ref = run_open_loop(np.zeros(12), i, np.zeros(6), 1.0)
    assert np.abs(out[:, 2] - ref[:, 2]).max() / np.abs(ref[:, 2]).max() < 1e-8
    # B @ B^+ w leaves ~1e-17 N in the other axes; the unstable modes amplify it 1e13-fold in 1 s, identically
    # in the plant and in the reference (both get the same B @ i), so the whole state is compared
    assert np.abs(out - ref).max() / np.abs(ref).max() < 1e-8


def test_coupled_motion_error_is_second_order_in_amplitude():
    # x-pitch, y-roll and yaw together: rotations about different axes couple through w x Iw and the
    # quaternion, so the linear ODE is only right to first order.  Absolute error ~ a^2 (measured: the ratio
    # for a factor 10 in amplitude is 100 within a few %), relative error ~ a (about 1e-3 at a = 1e-3 rad).
    def err(a):
        x0 = a * np.r_[1e-3, -1e-3, 0, 0.5, 0.7, 0.4, 0, 0, 0, 5.0, -4.0, 3.0]
        out, ref = run_open_loop(x0, np.zeros(8), np.zeros(6), 0.2)
        return np.abs(out - ref).max(), np.abs(ref).max()
    e1, r1 = err(1e-3)
    e2, _ = err(1e-4)
    assert 80 < e1 / e2 < 120, e1 / e2
    assert e1 / r1 < 5e-3


def test_touchdown_is_an_event_not_nan():
    p = make_plant(bounds=[[-0.2, 0.2], [-0.165, 0.165], [-0.2, 0.2]], body_radius=0.0275, body_length=0.119)
    p.set_external_wrench([0, 0, -20.0, 0, 0, 0], 0.0)  # beyond what the z stiffness holds
    events = []
    for _ in range(2000):
        events += p.step(DT, np.zeros(8))
    assert [e.surface for e in events] == ['floor']
    assert 0.1 < events[0].t < 2.0
    s = p.state
    assert np.all(np.isfinite(p.state_vector()))
    assert s.position[2] == pytest.approx(-0.2 + 0.0275, abs=1e-9)  # resting on the floor, level


def test_non_finite_external_wrench_rejected():
    p = make_plant()
    with pytest.raises(InputError, match='finite'):
        p.set_external_wrench([np.nan, 0, 0, 0, 0, 0], 0.0)
    with pytest.raises(InputError, match='shape'):
        p.set_external_wrench([1.0, 2.0], 0.0)


def test_external_wrench_effective_time():
    p = make_plant()
    p.set_external_wrench([0.1, 0, 0, 0, 0, 0], 0.005)
    applied = []
    for _ in range(10):
        p.step(DT, np.zeros(8))
        applied.append(p.external_wrench[0])
    assert applied == [0.0] * 5 + [0.1] * 5
