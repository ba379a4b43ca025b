"""Permanent magnets as equivalent coils (the paper's Eq. 12 and Table 2), and a higher-fidelity current sheet.

:func:`one_loop_magnet`: the paper's one loop, ``N = 1``, ``I = Br t / mu0`` (Eq. 12) at the mid-plane, mean
diameter for a ring; :func:`stacked_magnet`: the bound surface-current sheets as ``n`` loops (midpoint or
Gauss-Legendre); :func:`one_loop_cost`: what the one-loop assumption costs on the axis.  One magnet per call:
centre (3,) m, axis (3,) = direction of magnetisation, SI.  Derivation: ``src/msbs_core/docs/magnets.md``.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from msbs_core.errors import InputError
from msbs_core.physics.loop_field import loop_field
from msbs_core.physics.loop_force import LoopSet
from msbs_core.units import MU0


def _positive(name: str, value: float) -> float:
    v = float(value)
    if not np.isfinite(v) or v <= 0.0:
        msg = f'{name} must be a finite number > 0, got {value!r}'
        raise InputError(msg)
    return v


def _check_ring(outer_diameter: float, inner_diameter: float) -> tuple[float, float]:
    od = _positive('outer_diameter', outer_diameter)
    idia = float(inner_diameter)
    if not np.isfinite(idia) or idia < 0.0 or idia >= od:
        msg = f'inner_diameter must be 0 (disc) or in (0, outer_diameter={od!r}) m, got {inner_diameter!r}'
        raise InputError(msg)
    return od, idia


def _unit(axis: np.ndarray) -> np.ndarray:
    n = np.asarray(axis, float).reshape(3)
    norm = np.linalg.norm(n)
    if not np.isfinite(norm) or norm == 0.0:
        msg = f'magnet axis must be a finite non-zero 3-vector, got {axis!r}'
        raise InputError(msg)
    return n / norm


def equivalent_current(remanence: float, thickness: float, turns: int = 1) -> float:
    """Current of the coil equivalent to a permanent magnet, Eq. 12: ``I = Br l / (mu0 N)``.

    Args:
        remanence: Br, T (its sign is the polarity along the magnet axis).
        thickness: l, the magnet's length along its magnetisation, m (> 0).
        turns: N of the equivalent coil (>= 1); the result is the current per turn.

    Returns:
        I in amperes (per turn; N * I is the ampere-turns a :class:`LoopSet` carries).

    >>> round(equivalent_current(1.066, 0.025), 1)  # Table 2, large SmCo magnet: 2.1207e4 A
    21207.4
    """
    br = float(remanence)
    if not np.isfinite(br):
        msg = f'remanence must be a finite number in T, got {remanence!r}'
        raise InputError(msg)
    length = _positive('thickness', thickness)
    if isinstance(turns, bool) or int(turns) != turns or turns < 1:
        msg = f'turns must be an integer >= 1, got {turns!r}'
        raise InputError(msg)
    return br * length / (MU0 * int(turns))


def one_loop_radius(outer_diameter: float, inner_diameter: float = 0.0) -> float:
    """Radius of the paper's one-loop model (Table 2): mean diameter / 2 for a ring, OD / 2 for a disc, m."""
    od, idia = _check_ring(outer_diameter, inner_diameter)
    return 0.25 * (od + idia) if idia > 0.0 else 0.5 * od


def one_loop_magnet(center: np.ndarray, axis: np.ndarray, outer_diameter: float, inner_diameter: float,
                    thickness: float, remanence: float) -> LoopSet:
    """The paper's model of a magnet: one loop, N = 1, ``I = Br t / mu0`` at the mid-plane (Table 2).

    Args:
        center: (3,) magnet centre (middle of its thickness), m.
        axis: (3,) direction of magnetisation (the loop current is right-handed about it).
        outer_diameter, inner_diameter: m (inner 0 for a disc).
        thickness: along the axis, m.
        remanence: Br, T.

    Returns:
        LoopSet of one loop (radius per :func:`one_loop_radius`, currents in ampere-turns).
    """
    radius = one_loop_radius(outer_diameter, inner_diameter)
    current = equivalent_current(remanence, thickness, 1)
    return LoopSet(centers=np.asarray(center, float).reshape(1, 3), axes=_unit(axis).reshape(1, 3),
                   radii=np.array([radius]), currents=np.array([current]))


def stacked_magnet(center: np.ndarray, axis: np.ndarray, outer_diameter: float, inner_diameter: float,
                   thickness: float, remanence: float, n_layers: int = 16, rule: str = 'midpoint') -> LoopSet:
    """A magnet as its bound current sheets: ``n_layers`` loops at the outer radius (and, for a ring, at the inner).

    Args:
        center, axis, outer_diameter, inner_diameter, thickness, remanence: as :func:`one_loop_magnet`.
        n_layers: loops per sheet over the thickness (>= 1).
        rule: ``'midpoint'`` (equal currents ``Br t / (mu0 n)`` at the centres of n equal slices) or
            ``'gauss'`` (Gauss-Legendre nodes, currents ``Br t w_k / (2 mu0)``).

    Returns:
        LoopSet of ``n_layers`` (disc) or ``2 n_layers`` (ring: outer sheet first) loops, all with the magnet's
        axis; the inner loops carry the negative current.
    """
    od, idia = _check_ring(outer_diameter, inner_diameter)
    t = _positive('thickness', thickness)
    if isinstance(n_layers, bool) or int(n_layers) != n_layers or n_layers < 1:
        msg = f'n_layers must be an integer >= 1, got {n_layers!r}'
        raise InputError(msg)
    n = int(n_layers)
    total = equivalent_current(remanence, t, 1)
    if rule == 'midpoint':
        s = (np.arange(n) + 0.5) / n - 0.5  # slice centres, in units of the thickness
        w = np.full(n, 1.0 / n)
    elif rule == 'gauss':
        x, wg = np.polynomial.legendre.leggauss(n)
        s, w = 0.5 * x, 0.5 * wg
    else:
        msg = f"rule must be 'midpoint' or 'gauss', got {rule!r}"
        raise InputError(msg)
    n_hat = _unit(axis)
    centers = np.asarray(center, float).reshape(1, 3) + (t * s)[:, None] * n_hat
    radii = np.full(n, 0.5 * od)
    currents = total * w
    if idia > 0.0:
        centers = np.concatenate([centers, centers])
        radii = np.concatenate([radii, np.full(n, 0.5 * idia)])
        currents = np.concatenate([currents, -currents])
    return LoopSet(centers=centers, axes=np.tile(n_hat, (centers.shape[0], 1)), radii=radii, currents=currents)


def axial_field_exact(z: np.ndarray, outer_diameter: float, inner_diameter: float, thickness: float,
                      remanence: float) -> np.ndarray:
    """B along the axis of a uniformly magnetised cylinder / ring, closed form (outside and inside the magnet).

    ``B_z(z) = Br / 2 [f(Ro) - f(Ri)]``, ``f(R) = (z + t/2) / sqrt((z + t/2)^2 + R^2) - (z - t/2) / sqrt(...)``:
    the field of the finite solenoid formed by each sheet.  Inside the magnet this is B, not mu0 H.

    Args:
        z: axial positions from the magnet centre, m, any shape.
        outer_diameter, inner_diameter, thickness: m.  remanence: Br, T.

    Returns:
        B_z in tesla, the shape of ``z`` (along the magnetisation).
    """
    od, idia = _check_ring(outer_diameter, inner_diameter)
    h = 0.5 * _positive('thickness', thickness)
    z = np.asarray(z, float)

    def sheet(radius: float) -> np.ndarray:
        if radius == 0.0:
            return np.zeros_like(z)
        up, dn = z + h, z - h
        s_up, s_dn = np.hypot(up, radius), np.hypot(dn, radius)
        inside = up * dn <= 0.0  # the two terms add: no cancellation
        with np.errstate(divide='ignore', invalid='ignore'):
            # outside, u/s_u - d/s_d = R^2 (u^2 - d^2) / (s_u s_d (u s_d + d s_u)) without the far-field cancellation
            outside = radius**2 * 4.0 * h * z / (s_up * s_dn * (up * s_dn + dn * s_up))
        return np.where(inside, up / s_up - dn / s_dn, outside)

    return 0.5 * float(remanence) * (sheet(0.5 * od) - sheet(0.5 * idia))


@dataclass(frozen=True)
class OneLoopCost:
    """On-axis field of a magnet by three models, and the one-loop model's error (arrays of shape (D,))."""

    distance: np.ndarray  #: axial distance from the magnet centre, m
    exact: np.ndarray  #: closed-form B_z of the uniformly magnetised magnet, T
    stacked: np.ndarray  #: B_z of :func:`stacked_magnet`, T
    one_loop: np.ndarray  #: B_z of :func:`one_loop_magnet` (the paper's model), T
    one_loop_error: np.ndarray  #: (one_loop - exact) / |exact|
    stacked_error: np.ndarray  #: (stacked - exact) / |exact|
    one_loop_vs_stacked: np.ndarray  #: (one_loop - stacked) / |stacked|


def one_loop_cost(outer_diameter: float, inner_diameter: float, thickness: float, remanence: float,
                  distances: np.ndarray, n_layers: int = 32, rule: str = 'gauss') -> OneLoopCost:
    """How much the paper's one-loop model costs: the on-axis field vs the stacked model and the exact magnet.

    Args:
        outer_diameter, inner_diameter, thickness, remanence: the magnet (m, m, m, T).
        distances: (D,) distances along the axis from the magnet centre, m (outside the magnet: > t/2).
        n_layers, rule: of the reference :func:`stacked_magnet`.

    Returns:
        :class:`OneLoopCost`.

    >>> c = one_loop_cost(0.150, 0.050, 0.025, 1.066, [0.1, 1.0])
    >>> bool(abs(c.one_loop_error[-1] + 0.5) < 0.01)  # far away: half the dipole moment of the ring
    True
    """
    d = np.atleast_1d(np.asarray(distances, float))
    points = np.zeros((d.size, 3))
    points[:, 2] = d
    axis = np.array([0.0, 0.0, 1.0])
    origin = np.zeros(3)
    one = one_loop_magnet(origin, axis, outer_diameter, inner_diameter, thickness, remanence)
    stack = stacked_magnet(origin, axis, outer_diameter, inner_diameter, thickness, remanence, n_layers, rule)
    b_one = loop_field(points, one.centers, one.axes, one.radii, one.currents)[:, 2]
    b_stack = loop_field(points, stack.centers, stack.axes, stack.radii, stack.currents)[:, 2]
    b_exact = axial_field_exact(d, outer_diameter, inner_diameter, thickness, remanence)
    return OneLoopCost(distance=d, exact=b_exact, stacked=b_stack, one_loop=b_one,
                       one_loop_error=(b_one - b_exact) / np.abs(b_exact),
                       stacked_error=(b_stack - b_exact) / np.abs(b_exact),
                       one_loop_vs_stacked=(b_one - b_stack) / np.abs(b_stack))
