"""Sensor, amplifier, allocation and controller design in isolation."""
from __future__ import annotations

import logging
import math

import numpy as np
import pytest
from msbs_core.components.amplifier import Amplifier
from msbs_core.components.sensor import NOT_KNOWN, LaserSensor
from msbs_core.control.allocation import Allocator
from msbs_core.control.law import decode_pose
from msbs_core.control.pd import axis_margins, closed_loop_eigenvalues, design_pd
from msbs_core.errors import InputError, UnstableDesignError
from msbs_core.rig.paper import MODEL_INERTIA, MODEL_MASS, load_table3

TABLE = load_table3()
DESIGN_ARGS = {'bandwidth_hz': 10.0, 'damping': 0.7, 'dt': 1e-3, 'loop_delay': 2e-3, 'current_lag': 1e-3,
                   'derivative_filter_hz': 100.0, 'min_phase_margin_deg': 20.0, 'min_gain_margin_db': 3.0}


def test_amplifier_lag_is_the_exact_zoh_solution():
    amp = Amplifier(dt=1e-3, delay=0.0, tau=5e-3, limit=100.0)
    out = [amp.step(np.full(8, 10.0))[0] for _ in range(20)]
    t = 1e-3 * np.arange(1, 21)
    np.testing.assert_allclose(out, 10.0 * (1 - np.exp(-t / 5e-3)), rtol=1e-13)


def test_amplifier_delay_and_saturation():
    amp = Amplifier(dt=1e-3, delay=2e-3, tau=0.0, limit=3.0)
    cmd = np.array([5.0, -5.0, 1.0, 0, 0, 0, 0, 0])
    outs = [amp.step(cmd) for _ in range(4)]
    assert np.all(outs[0] == 0) and np.all(outs[1] == 0)
    np.testing.assert_array_equal(outs[2][:3], [3.0, -3.0, 1.0])
    with pytest.raises(InputError):
        amp.step(np.full(8, np.inf))


def test_sensor_latency_quantisation_and_rate():
    s = LaserSensor(rate=500.0, noise_std=np.zeros(6), resolution=np.full(6, 1e-6), latency=4e-3, seed=0)
    out = []
    for k in range(12):
        y = s.sample(k * 1e-3, np.full(6, k * 1e-3 + 0.3e-6))
        out.append(None if y is None else y[0])
    # a sample every other period; each is 2 samples (4 ms) old; the first reading stands in until then
    assert out[1::2] == [None] * 6
    got = out[0::2]
    np.testing.assert_allclose(got, [0.0, 0.0, 0.0, 0.002, 0.004, 0.006], atol=1e-12)


def test_sensor_noise_seeded_and_per_axis():
    std = np.array([2e-6, 4e-6, 1e-6, 5e-5, 3e-5, 1e-5])
    a = LaserSensor(1000.0, std, np.zeros(6), 0.0, seed=7)
    b = LaserSensor(1000.0, std, np.zeros(6), 0.0, seed=7)
    c = LaserSensor(1000.0, std, np.zeros(6), 0.0, seed=8)
    # the sensor hands out position + quaternion (the message encoding); the controller decodes it
    ya, yb, yc = (np.array([decode_pose(s.sample(k * 1e-3, np.zeros(6)).tolist()) for k in range(5000)])
                  for s in (a, b, c))
    np.testing.assert_array_equal(ya, yb)
    assert not np.any(ya == yc)
    np.testing.assert_allclose(ya.std(axis=0), std, rtol=0.05)


def test_allocation_min_norm_and_direction_preserving_saturation():
    B = TABLE.current_gain
    alloc = Allocator(B, limit=5.0)
    w = np.array([0.1, -0.05, 0.2, 1e-3, -2e-3, 1e-4])
    i = alloc.allocate(w)
    np.testing.assert_allclose(B @ i, w, atol=1e-14)
    assert not alloc.saturated
    # minimum norm: orthogonal to B's null space
    null = np.linalg.svd(B)[2][6:]
    np.testing.assert_allclose(null @ i, 0.0, atol=1e-12)
    big = 50 * w
    i2 = alloc.allocate(big)
    assert alloc.saturated and np.abs(i2).max() == pytest.approx(5.0)
    achieved = B @ i2
    np.testing.assert_allclose(achieved / np.linalg.norm(achieved), big / np.linalg.norm(big), atol=1e-12)


def test_design_gains_and_margins():
    d = design_pd(TABLE.stiffness, MODEL_MASS, MODEL_INERTIA, **DESIGN_ARGS)
    wn = 2 * math.pi * 10.0
    assert d.kp[0] == pytest.approx(MODEL_MASS * wn ** 2 + TABLE.stiffness[0, 0])
    assert d.kd[4] == pytest.approx(2 * 0.7 * wn * MODEL_INERTIA[1, 1])
    for j, m in enumerate(d.margins):
        assert m.stable and 20 < m.phase_margin_deg < 90 and m.gain_margin_upper_db > 3
        k = TABLE.stiffness[j, j]
        if k > 0:  # open-loop unstable axis: the gain may shrink by at most k / kp
            assert m.gain_margin_lower_db == pytest.approx(20 * math.log10(k / d.kp[j]), abs=1e-9)
        # the delay margin is what it says: adding it brings the phase margin to zero
        T = d.loop_delay + m.delay_margin_s
        m2 = axis_margins(m.axis, d.inertia6[j], k, d.kp[j], d.kd[j], d.tau_d, d.current_lag, T, d.dt)
        assert abs(m2.phase_margin_deg) < 0.5


def test_coupled_closed_loop_eigenvalues_in_left_half_plane():
    d = design_pd(TABLE.stiffness, MODEL_MASS, MODEL_INERTIA, **DESIGN_ARGS)
    ev = closed_loop_eigenvalues(d)
    assert ev.real.max() < -1.0
    # the same check sees an unstable loop: kd = 0 leaves the destabilising axes undamped or worse
    from dataclasses import replace
    bad = replace(d, kd=np.zeros(6))
    assert closed_loop_eigenvalues(bad).real.max() > 0


def test_unstable_gains_refused_naming_the_margin():
    d = design_pd(TABLE.stiffness, MODEL_MASS, MODEL_INERTIA, **DESIGN_ARGS)
    kp = d.kp.copy()
    kp[4] = 0.5 * TABLE.stiffness[4, 4]  # below the pitch stiffness
    with pytest.raises(UnstableDesignError, match='axis pitch.*lower gain margin'):
        design_pd(TABLE.stiffness, MODEL_MASS, MODEL_INERTIA, **DESIGN_ARGS, gains={'kp': kp, 'kd': d.kd})
    with pytest.raises(UnstableDesignError, match='phase margin'):
        design_pd(TABLE.stiffness, MODEL_MASS, MODEL_INERTIA, **{**DESIGN_ARGS, 'bandwidth_hz': 40.0})


def test_setpoint_validation(caplog):
    from msbs_core.sim.simulation import Simulation
    sim = Simulation(noise=False)
    with pytest.raises(InputError, match='finite'):
        sim.controller.set_setpoint([0, 0, np.nan, 0, 0, 0], 0.0)
    with caplog.at_level(logging.WARNING, logger='msbs_core.control.law'):
        r = sim.controller.clamp_setpoint([0.05, 0, -0.04, 0, 0, 0])
    assert r[0] == pytest.approx(0.010)
    assert 'clamped' in caplog.text and 'x=0.05' in caplog.text


def test_pipelined_sensor_and_amplifier_give_the_same_sequence():
    """peek (sensor) and push/advance (amplifier) let a ROS node publish a period early: same outputs."""
    rng = np.random.default_rng(1)
    poses = rng.normal(size=(40, 6)) * 1e-4
    for rate, latency in ((1000.0, 1e-3), (500.0, 4e-3), (1000.0, 0.0)):
        a = LaserSensor(rate, np.full(6, 2e-6), np.full(6, 1e-6), latency, seed=3)
        b = LaserSensor(rate, np.full(6, 2e-6), np.full(6, 1e-6), latency, seed=3)
        early = {}
        for k in range(40):
            t = k * 1e-3
            ya = a.sample_tuple(t, tuple(poses[k]))
            yb = b.sample_tuple(t, tuple(poses[k]))
            assert ya == yb
            if k in early:
                assert early.pop(k) == ya  # what was published ahead is what the period gives
            ahead = b.peek((k + 1) * 1e-3)
            if ahead is not NOT_KNOWN:
                early[k + 1] = ahead
        if latency == 0.0:
            assert b.peek(1.0) is NOT_KNOWN  # no latency: the output needs the pose of its own period
    cmds = rng.normal(size=(30, 8)) * 30.0
    for delay in (1e-3, 3e-3):
        ref = Amplifier(1e-3, delay, 1e-3, 40.0)
        pipe = Amplifier(1e-3, delay, 1e-3, 40.0)
        expected = [ref.step_list(c.tolist()) for c in cmds]
        got = [pipe.advance() for _ in range(pipe.known_ahead)]  # known before any command
        for c in cmds:
            pipe.push(c.tolist())
            got += [pipe.advance() for _ in range(pipe.known_ahead)]
        assert got[:30] == expected and len(got) == 30 + ref.delay_periods
