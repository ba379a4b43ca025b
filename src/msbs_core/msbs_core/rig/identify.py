"""Geometry identification: fit a symmetric rig layout to a target derivative table (the paper's Table 3).

:class:`SymmetricGeometry` describes the rig by a few symmetric parameters, :func:`derivative_table` computes
its table (finite differences with Richardson refinement for the pose rows, the exact coil gains for the current
rows) and :func:`identify` fits the free parameters under the weight-equilibrium constraint.  The layout, its
symmetry and what the fit found: ``src/msbs_core/docs/identify.md`` and README "Identification".
"""
from __future__ import annotations

from dataclasses import dataclass, fields, replace

import numpy as np

from msbs_core import units
from msbs_core.errors import InputError
from msbs_core.physics.loop_force import LoopSet, WrenchEvaluator, quadrature_order
from msbs_core.rig.paper import ELECTROMAGNET, EQUILIBRIUM_DEPTH, LARGE_MAGNET, MODEL_MASS, SMALL_MAGNET

#: mirror signs (sx, sy) of the four coils of a group, in coil order (coil 0 = the group's reference coil).
#: Coil 0 sits at (+x, -y): in the paper's table frame that is (X, Y) = (+y, +x), quadrant I.
QUADRANTS = ((1, 1), (1, -1), (-1, -1), (-1, 1))


@dataclass(frozen=True)
class CoilGroup:
    """Four mirror-symmetric coils: the reference coil at rig (x, -y, z) with axis ~ (ax, -ay, az).

    Attributes:
        x, y: m, horizontal offsets of the group (coil k at (sx * x, -sy * y, z), (sx, sy) = QUADRANTS[k]).
        z: m, height of the coil centres.
        ax, ay: dimensionless horizontal components of the reference coil's (unnormalised) axis.
        polarity: +1 or -1, the sign of the axis' z component (az = polarity).
    """

    x: float
    y: float
    z: float
    ax: float = 0.0
    ay: float = 0.0
    polarity: float = -1.0

    def centers_axes(self) -> tuple[np.ndarray, np.ndarray]:
        """Centres (4, 3) m and unit axes (4, 3) of the group's coils, in coil order."""
        c = np.array([[sx * self.x, -sy * self.y, self.z] for sx, sy in QUADRANTS])
        a = np.array([[sx * self.ax, -sy * self.ay, self.polarity] for sx, sy in QUADRANTS])
        return c, a / np.linalg.norm(a, axis=1, keepdims=True)


@dataclass(frozen=True)
class SymmetricGeometry:
    """The symmetric rig layout the identification fits (SI, REP 103 rig frame).

    Attributes:
        pm_half_separation: h, m: the large magnets' loops at z = +-h.
        magnet_half_spacing: d, m: the model's magnet loops at body x = +-d.
        magnet_offset_z: z_m, m: their body-frame height above the centre of mass.
        upper, lower: the coil groups (coils 0-3 and 4-7).
        turns_factor: ampere-turns per ampere = turns * turns_factor (1 for the printed coil).
        equilibrium_z: m, the rig-frame height of the model's CoM at the zero-current equilibrium.
        mass: kg, the model's mass (weight = mass * gravity).
        pm_radius, pm_current: the large magnets' loop radius (m) and current (A), Table 2.
        magnet_radius, magnet_current: the model magnets' loop radius (m) and current (A), Table 2.
        coil_radius: m, mean radius of the electromagnets' winding; turns: their turn count.
        gravity: m/s^2.
    """

    pm_half_separation: float
    magnet_half_spacing: float
    magnet_offset_z: float
    upper: CoilGroup
    lower: CoilGroup
    turns_factor: float = 1.0
    equilibrium_z: float = -EQUILIBRIUM_DEPTH  #: Sec. 3.3
    mass: float = MODEL_MASS  #: Table 1
    pm_radius: float = 0.5 * LARGE_MAGNET['coil_diameter']  #: Table 2
    pm_current: float = LARGE_MAGNET['current']
    magnet_radius: float = 0.5 * SMALL_MAGNET['coil_diameter']
    magnet_current: float = SMALL_MAGNET['current']
    coil_radius: float = 0.5 * ELECTROMAGNET['mean_diameter']  #: Sec. 3.2
    turns: int = ELECTROMAGNET['turns']
    gravity: float = units.G0

    # -- loops -----------------------------------------------------------------------------------------------
    def body_loops(self) -> LoopSet:
        """The model's magnets in the body frame (origin at the CoM)."""
        d, zm = self.magnet_half_spacing, self.magnet_offset_z
        return LoopSet([[d, 0.0, zm], [-d, 0.0, zm]], [[0.0, 0.0, 1.0]] * 2, [self.magnet_radius] * 2,
                       [self.magnet_current] * 2)

    def magnet_loops(self) -> LoopSet:
        """The two large permanent magnets, rig frame."""
        h = self.pm_half_separation
        return LoopSet([[0.0, 0.0, h], [0.0, 0.0, -h]], [[0.0, 0.0, 1.0], [0.0, 0.0, -1.0]],
                       [self.pm_radius] * 2, [self.pm_current] * 2)

    def coil_loops(self) -> LoopSet:
        """The 8 electromagnets, rig frame, currents = ampere-turns per ampere."""
        cu, au = self.upper.centers_axes()
        cl, al = self.lower.centers_axes()
        return LoopSet(np.vstack([cu, cl]), np.vstack([au, al]), [self.coil_radius] * 8,
                       [self.turns * self.turns_factor] * 8)

    @property
    def equilibrium_position(self) -> np.ndarray:
        return np.array([0.0, 0.0, self.equilibrium_z])

    def as_dict(self) -> dict:
        """Plain nested dict (for YAML/JSON reports)."""
        out = {}
        for f in fields(self):
            v = getattr(self, f.name)
            out[f.name] = {g.name: float(getattr(v, g.name)) for g in fields(v)} if isinstance(v, CoilGroup) \
                else (int(v) if f.name == 'turns' else float(v))
        return out


#: names of the fittable parameters: SymmetricGeometry fields, or 'upper.x' style for the coil groups
PARAMETERS = ('pm_half_separation', 'magnet_half_spacing', 'magnet_offset_z', 'turns_factor',
              *(f'{g}.{k}' for g in ('upper', 'lower') for k in ('x', 'y', 'z', 'ax', 'ay')))


def _check_parameter(name: str) -> None:
    if name not in PARAMETERS:
        raise InputError(f'unknown geometry parameter {name!r}; expected one of {PARAMETERS}')


def get_parameter(geometry: SymmetricGeometry, name: str) -> float:
    _check_parameter(name)
    if '.' in name:
        group, key = name.split('.')
        return float(getattr(getattr(geometry, group), key))
    return float(getattr(geometry, name))


def with_parameters(geometry: SymmetricGeometry, names, values) -> SymmetricGeometry:
    """A copy of ``geometry`` with the named parameters set to ``values``."""
    top: dict[str, float] = {}
    groups: dict[str, dict[str, float]] = {'upper': {}, 'lower': {}}
    for name, value in zip(names, values):
        _check_parameter(name)
        if '.' in name:
            group, key = name.split('.')
            groups[group][key] = float(value)
        else:
            top[name] = float(value)
    for group, changes in groups.items():
        if changes:
            top[group] = replace(getattr(geometry, group), **changes)
    return replace(geometry, **top)


# -- the derivative table ----------------------------------------------------------------------------------------
def _evaluator(geometry: SymmetricGeometry, n_quad: int | None) -> WrenchEvaluator:
    body = geometry.body_loops()
    sources = LoopSet.concat(geometry.coil_loops(), geometry.magnet_loops())
    if n_quad is None:
        n_quad = quadrature_order(body.transformed(np.eye(3), geometry.equilibrium_position), sources, tol=1e-14)
    return WrenchEvaluator(body, sources, n_quad)


def _magnet_wrench(ev: WrenchEvaluator, rotation: np.ndarray, position: np.ndarray) -> np.ndarray:
    m = ev.matrix(rotation, position)
    return m[:, 8:] @ ev.sources.currents[8:]


def derivative_table(geometry: SymmetricGeometry, step: float = 2e-3, levels: int = 3,
                     n_quad: int | None = None) -> tuple[np.ndarray, np.ndarray]:
    """The rig's Table 3 at the pose (0, 0, equilibrium_z), identity attitude, and the zero-current wrench there.

    Pose rows: central differences of the magnets' wrench with steps step, step/2, ..., step/2^(levels-1)
    (m for x, y, z; rad for rotations about the rig axes, applied as R = exp(theta) R0 about the CoM), refined by
    Richardson extrapolation (error ~ step^(2 levels)).  Current rows: the exact wrench per ampere of each coil.

    Returns:
        table (14, 6): rows x, y, z, roll, pitch, yaw, I0..I7; columns Fx, Fy, Fz, Mx, My, Mz; N/m, N, N m/m,
        N m/rad, N/A, N m/A; moments about the model's CoM, rig frame.
        wrench0 (6,): the magnets' wrench on the model at the pose (N, N m), weight not included.
    """
    ev = _evaluator(geometry, n_quad)
    p0 = geometry.equilibrium_position
    r0 = np.eye(3)
    table = np.zeros((14, 6))
    for j in range(6):
        estimates = []
        for level in range(levels):
            h = step / 2 ** level
            dp = np.zeros(3)
            if j < 3:
                dp[j] = h
                wp = _magnet_wrench(ev, r0, p0 + dp)
                wm = _magnet_wrench(ev, r0, p0 - dp)
            else:
                dp[j - 3] = h
                from scipy.spatial.transform import Rotation  # scipy's rotations: only when fitting

                wp = _magnet_wrench(ev, Rotation.from_rotvec(dp).as_matrix() @ r0, p0)
                wm = _magnet_wrench(ev, Rotation.from_rotvec(-dp).as_matrix() @ r0, p0)
            estimates.append((wp - wm) / (2 * h))
        for k in range(1, levels):  # Richardson: eliminate the h^2, h^4, ... error terms
            factor = 4.0 ** k
            estimates = [(factor * estimates[i + 1] - estimates[i]) / (factor - 1) for i in range(len(estimates) - 1)]
        table[j] = estimates[0]
    m = ev.matrix(r0, p0)
    table[6:] = (m[:, :8] * ev.sources.currents[:8]).T
    wrench0 = m[:, 8:] @ ev.sources.currents[8:]
    return table, wrench0


def equilibrium_height(geometry: SymmetricGeometry, tol: float = 1e-10, n_quad: int | None = None) -> float:
    """The zero-current equilibrium height of the CoM on the rig axis (m): Fz(z) = m g by Newton's method.

    By the layout's symmetry the horizontal force and the moments vanish on the axis at zero attitude.
    """
    ev = _evaluator(geometry, n_quad)
    weight = geometry.mass * geometry.gravity
    z = geometry.equilibrium_z
    for _ in range(50):
        h = 1e-5
        f = _magnet_wrench(ev, np.eye(3), np.array([0, 0, z]))[2] - weight
        df = (_magnet_wrench(ev, np.eye(3), np.array([0, 0, z + h]))[2]
              - _magnet_wrench(ev, np.eye(3), np.array([0, 0, z - h]))[2]) / (2 * h)
        dz = -f / df
        z += float(np.clip(dz, -0.005, 0.005))
        if abs(dz) < tol:
            return z
    raise InputError(f'no zero-current equilibrium found near z = {geometry.equilibrium_z} m '
                     f'(last force residual {f:.3e} N)')


# -- residuals and the fit ---------------------------------------------------------------------------------------
def zero_scales(target: np.ndarray) -> np.ndarray:
    """Scale (14, 6) for entries whose target is zero: the largest |entry| of the row, or, for a row that is
    zero (all entries below 1e-8 of the block's largest: round-off of a computed table), the median of the
    other rows' maxima in the same block (pose rows, current rows)."""
    target = np.asarray(target, float)
    row_max = np.abs(target).max(axis=1)
    out = np.empty_like(target)
    for block in (slice(0, 6), slice(6, 14)):
        maxima = row_max[block]
        real = maxima > 1e-8 * maxima.max() if maxima.max() > 0 else np.zeros(maxima.shape, bool)
        fallback = np.median(maxima[real]) if np.any(real) else 1.0
        out[block] = np.where(real, maxima, fallback)[:, None]
    return out


def table_residuals(model: np.ndarray, target: np.ndarray, scales: np.ndarray | None = None,
                    zero_threshold: float = 1e-6) -> np.ndarray:
    """Per-entry residuals (14, 6): (model - target) / |target| where the target is non-zero, and
    model / scale (see :func:`zero_scales`) where it is zero.

    An entry counts as zero when |target| <= zero_threshold * scale (a computed table carries round-off
    ~1e-11 of its row in the entries that vanish by symmetry; the printed table has exact zeros).
    """
    target = np.asarray(target, float)
    scales = zero_scales(target) if scales is None else scales
    nonzero = np.abs(target) > zero_threshold * scales
    return np.where(nonzero, (model - target) / np.where(nonzero, np.abs(target), 1.0), model / scales)


@dataclass(frozen=True)
class IdentifyResult:
    """What :func:`identify` returns.

    Attributes:
        geometry: the fitted layout.
        table: (14, 6) its derivative table (SI, rig frame, see :func:`derivative_table`).
        relative: (14, 6) per-entry residuals vs the target (see :func:`table_residuals`).
        weight_error: (Fz - m g) / (m g) at the equilibrium pose, zero current.
        equilibrium_z: m, the actual zero-current equilibrium height of the fitted rig.
        cost: the final least-squares cost (half the sum of squared weighted residuals).
        names, values: the fitted parameters.
        nfev: function evaluations.
    """

    geometry: SymmetricGeometry
    table: np.ndarray
    relative: np.ndarray
    weight_error: float
    equilibrium_z: float
    cost: float
    names: tuple[str, ...]
    values: np.ndarray
    nfev: int


def identify(target_table_si, initial: SymmetricGeometry, free=PARAMETERS, *, rows=None,
             weight_equilibrium: float = 100.0, bounds: dict | None = None, step: float = 2e-3, levels: int = 2,
             max_nfev: int = 200, xtol: float = 1e-12, n_quad: int | None = None) -> IdentifyResult:
    """Fit the free parameters of ``initial`` to a target derivative table with the weight-equilibrium constraint.

    Args:
        target_table_si: (14, 6) target table, SI, REP 103 rig frame, moments about the CoM (e.g.
            ``msbs_core.rig.paper.load_table3().si``).
        initial: the starting layout; parameters not in ``free`` stay as given (polarities are never fitted:
            try both signs from different starts).
        free: names from :data:`PARAMETERS`.
        rows: optional iterable of the row indices (0-13) to fit (default all).
        weight_equilibrium: weight of the residual (Fz - m g) / (m g) at (0, 0, equilibrium_z) against the
            per-entry relative residuals.
        bounds: optional {name: (low, high)} (SI); e.g. keep coils outside the test section.
        step, levels: the finite-difference step (m, rad) and Richardson levels used inside the fit (the
            returned table is recomputed with three levels).
        max_nfev, xtol: passed to scipy.optimize.least_squares.

    Returns:
        :class:`IdentifyResult`.
    """
    target = np.asarray(target_table_si, float)
    if target.shape != (14, 6) or not np.all(np.isfinite(target)):
        raise InputError(f'target table must be a finite 14x6 array (rows x..yaw, I0..I7; columns Fx..Mz), '
                         f'got shape {target.shape}')
    names = tuple(free)
    for name in names:
        get_parameter(initial, name)
    row_mask = np.zeros(14, bool)
    row_mask[list(range(14)) if rows is None else list(rows)] = True
    scales = zero_scales(target)
    x0 = np.array([get_parameter(initial, n) for n in names])
    lo = np.full(len(names), -np.inf)
    hi = np.full(len(names), np.inf)
    for i, name in enumerate(names):
        if bounds and name in bounds:
            lo[i], hi[i] = bounds[name]
    x0 = np.clip(x0, np.where(np.isfinite(lo), lo, x0), np.where(np.isfinite(hi), hi, x0))
    weight = initial.mass * initial.gravity

    def residual(x: np.ndarray) -> np.ndarray:
        g = with_parameters(initial, names, x)
        table, w0 = derivative_table(g, step=step, levels=levels, n_quad=n_quad)
        r = table_residuals(table, target, scales)[row_mask].ravel()
        return np.append(r, weight_equilibrium * (w0[2] - weight) / weight)

    scale = np.array([1.0 if n in ('turns_factor',) or n.endswith(('.ax', '.ay')) else 0.05 for n in names])
    from scipy.optimize import least_squares  # imported here: `msbs` starts without scipy.optimize

    sol = least_squares(residual, x0, bounds=(lo, hi), x_scale=scale, max_nfev=max_nfev, xtol=xtol,
                        ftol=1e-15, gtol=1e-15, diff_step=1e-7)
    geometry = with_parameters(initial, names, sol.x)
    table, w0 = derivative_table(geometry, step=step, levels=3, n_quad=n_quad)
    return IdentifyResult(geometry=geometry, table=table, relative=table_residuals(table, target, scales),
                          weight_error=float((w0[2] - weight) / weight),
                          equilibrium_z=equilibrium_height(geometry, n_quad=n_quad), cost=float(sol.cost),
                          names=names, values=sol.x.copy(), nfev=int(sol.nfev))


#: the layout identified from the paper's Table 3 (round starting values; ``docs/identify.md``)
PAPER_START = SymmetricGeometry(pm_half_separation=0.212896643, magnet_half_spacing=0.0275009782,
                                magnet_offset_z=-0.000107889886,
                                upper=CoilGroup(x=0.095, y=0.095, z=0.185, polarity=-1.0),
                                lower=CoilGroup(x=0.095, y=0.095, z=-0.185, polarity=-1.0))
