"""Complete elliptic integrals K(m) and E(m) (parameter m = k^2, 0 <= m < 1) by the arithmetic-geometric mean,
vectorised, with no scipy: ``K = pi / (2 AGM(1, sqrt(1 - m)))``, ``E = K (1 - sum_n 2^(n-1) c_n^2)``, c_0^2 = m
(Abramowitz and Stegun 17.6).  The rounds run until every element's c_n is below 1e-8 of its mean (quadratic
convergence: the next round leaves the mean within 3e-17), 4-6 rounds for m <= 0.999.  The compiled coil model
(``kernel.loop.elliptic_ke``) is the same iteration, element by element.  Against scipy's ``ellipk``/``ellipe``:
``test/core/test_elliptic.py``.
"""
from __future__ import annotations

import numpy as np


def ellipke(m) -> tuple[np.ndarray, np.ndarray]:
    """(K(m), E(m)) for m (any shape, 0 <= m < 1); K is inf at m = 1, nan outside [0, 1]."""
    m = np.asarray(m, dtype=float)
    a = np.ones_like(m)
    b = np.sqrt(1.0 - m)
    total = 0.5 * m
    power = 0.5
    for _ in range(40):
        c = 0.5 * (a - b)
        a, b = 0.5 * (a + b), np.sqrt(a * b)
        power *= 2.0
        total = total + power * c * c
        if not np.any(c > 1e-8 * a):  # nan compares False: a bad m ends the rounds too
            break
    k = 0.5 * np.pi / a
    return k, k * (1.0 - total)
