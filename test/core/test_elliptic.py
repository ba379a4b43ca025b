"""physics.elliptic (the AGM) against scipy's ellipk/ellipe (Cephes) over the parameter range, and two closed
values: K(0) = E(0) = pi/2, E(1) = 1 (the limit)."""
from __future__ import annotations

import math

import numpy as np
from msbs_core.physics.elliptic import ellipke
from scipy.special import ellipe, ellipk


def test_agm_equals_scipy_to_a_few_ulp():
    m = np.linspace(0.0, 0.99, 2001)
    k, e = ellipke(m)
    assert np.max(np.abs(k / ellipk(m) - 1.0)) < 1e-15 and np.max(np.abs(e / ellipe(m) - 1.0)) < 1e-15
    # near m = 1 (neighbouring filaments of a coil) E = K (1 - sum) loses about K's size in ulps: 3e-15 at 1 - 1e-11
    m = 1.0 - np.logspace(-2, -12, 200)
    k, e = ellipke(m)
    assert np.max(np.abs(k / ellipk(m) - 1.0)) < 1e-15 and np.max(np.abs(e / ellipe(m) - 1.0)) < 1e-14
    k0, e0 = ellipke(0.0)
    assert k0 == e0 == math.pi / 2
    assert abs(ellipke(1.0 - 1e-15)[1] - 1.0) < 1e-13
