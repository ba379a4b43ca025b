"""Coil electrical data: resistance and self-inductance of a circular coil from its winding, SI.

Resistance ``R = rho N 2 pi a / (pi d^2 / 4)`` (wire of bare diameter d, mean turn length 2 pi a, resistivity at
20 C).  Self-inductance of a circular coil of rectangular cross-section (mean radius a, radial width c, axial
height b, N turns, uniform current density) by Lyle's method of filaments: the cross-section is cut into
``n x n`` cells, each a thin ring of N / n^2 turns at its centre; ``L = (N / n^2)^2 (sum_{i != j} M_ij +
sum_i L_i)`` with the coaxial-loop mutual inductance (Maxwell, complete elliptic integrals) and each cell's own
inductance ``mu0 r (ln(8 r / g) - 2)`` with g = 0.2235 (b' + c') the geometric mean distance of a rectangle
(Maxwell); the sum converges as 1/n^2 and two grids are Richardson-extrapolated.  Independent check (tests):
Stefan's closed form (Rosa & Grover, Bull. Bur. Standards 8 (1912), formula 90).
"""
from __future__ import annotations

import math
from functools import lru_cache

import numpy as np

from msbs_core.physics.elliptic import ellipke
from msbs_core.units import MU0

#: resistivity at 20 C, ohm m (IEC 60028 annealed copper; aluminium 1350)
RESISTIVITY = {'copper': 1.7241e-8, 'aluminium': 2.8264e-8}


def mutual_inductance(a: np.ndarray, b: np.ndarray, z: np.ndarray) -> np.ndarray:
    """Mutual inductance (H) of coaxial circular filaments of radii a, b (m) a distance z (m) apart (arrays
    broadcast): ``M = mu0 sqrt(a b) ((2/k - k) K(k^2) - 2/k E(k^2))``, ``k^2 = 4 a b / ((a + b)^2 + z^2)``."""
    a, b, z = np.broadcast_arrays(np.asarray(a, float), np.asarray(b, float), np.asarray(z, float))
    m = 4 * a * b / ((a + b) ** 2 + z * z)
    k = np.sqrt(m)
    big_k, big_e = ellipke(m)  # the AGM, not scipy.special: every node reads the rig file, none imports scipy for it
    return MU0 * np.sqrt(a * b) * ((2 / k - k) * big_k - 2 / k * big_e)


def _filament_sum(a: float, c: float, b: float, turns: float, n: int) -> float:
    r = a + c * ((np.arange(n) + 0.5) / n - 0.5)
    z = b * ((np.arange(n) + 0.5) / n - 0.5)
    rr, zz = (v.ravel() for v in np.meshgrid(r, z, indexing='ij'))
    i, j = np.triu_indices(rr.size, 1)
    mutual = 2.0 * float(np.sum(mutual_inductance(rr[i], rr[j], zz[i] - zz[j])))
    g = 0.2235 * (b / n + c / n)
    own = float(np.sum(MU0 * rr * (np.log(8 * rr / g) - 2.0)))
    return (turns / rr.size) ** 2 * (mutual + own)


@lru_cache(maxsize=256)
def coil_inductance(mean_radius: float, width: float, height: float, turns: float, n: int = 12) -> float:
    """Self-inductance (H) of a circular coil of rectangular cross-section (module docstring).

    Args: mean_radius a (m); width c radial and height b axial of the winding (m); turns N; n cells per side.
    """
    coarse = _filament_sum(mean_radius, width, height, turns, n)
    fine = _filament_sum(mean_radius, width, height, turns, 2 * n)
    return (4.0 * fine - coarse) / 3.0


def stefan_inductance(mean_radius: float, width: float, height: float, turns: float) -> float:
    """Stefan's formula for a coil of square cross-section (width == height), H: the independent check.

    ``L = mu0 a N^2 ((1 + (3 b^2 + c^2) / (96 a^2)) ln(8 a / d) - y1 + b^2 / (16 a^2) y2)``, d = sqrt(b^2 + c^2),
    y1 = 0.848340, y2 = 0.816225 for b / c = 1 (Rosa & Grover 1912, formula 90 and its table).
    """
    if not math.isclose(width, height):
        raise ValueError('stefan_inductance: tabulated constants only for a square cross-section')
    a, b, c = mean_radius, height, width
    d = math.hypot(b, c)
    return MU0 * a * turns ** 2 * ((1 + (3 * b * b + c * c) / (96 * a * a)) * math.log(8 * a / d) - 0.848340
                                   + b * b / (16 * a * a) * 0.816225)


def wire_resistance(mean_radius: float, turns: float, wire_diameter: float, material: str) -> float:
    """Resistance (ohm) of N turns of round wire (bare diameter, m) of ``material`` at 20 C, mean radius (m)."""
    return RESISTIVITY[material] * turns * 2 * math.pi * mean_radius / (math.pi * wire_diameter ** 2 / 4)
