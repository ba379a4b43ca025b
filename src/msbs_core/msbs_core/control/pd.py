"""Six independent PD loops (X, Y, Z, roll, pitch, yaw): their design, margins and control law.

Design per axis ``M_j s^2 x = k_j x + w``: ``kp = M wn^2 + k``, ``kd = 2 zeta wn M`` (classical pole placement,
paper Sec. 3.4), checked on the loop with its delays and lags.  Law: ``w = kp (r - y) - kd dy/dt - K (r - r_eq)``
(derivative on the filtered measurement, stiffness feed-forward), allocated to the coils; per-sample Eq. 13
estimate of the external wrench.  Derivation, margins and the loop transfer function: ``docs/pd_design.md``.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from msbs_core import units
from msbs_core.components.rotation import rpy_from_quat_s
from msbs_core.control.allocation import Allocator
from msbs_core.control.law import Pose6, SetpointLaw, checked_measurement
from msbs_core.errors import InputError, UnstableDesignError

AXES = units.POSE_NAMES
ZERO6 = (0.0,) * 6


@dataclass(frozen=True)
class AxisMargins:
    """Classical margins of one loop (``docs/pd_design.md``)."""

    axis: str
    crossover_hz: float
    phase_margin_deg: float
    gain_margin_upper_db: float  #: +inf if the phase never crosses -180 deg above the crossover
    gain_margin_lower_db: float  #: -inf for an open-loop stable axis (no lower limit)
    delay_margin_s: float
    stable: bool  #: the single-axis closed loop (Pade delays) has all poles in the left half plane


@dataclass(frozen=True)
class PDDesign:
    """Gains (SI: N/m, N s/m, N m/rad, N m s/rad) and the numbers they came from."""

    kp: np.ndarray
    kd: np.ndarray
    tau_d: float
    bandwidth_hz: float
    damping: float
    loop_delay: float  #: s, T = latency + delay + dt/2 of the loop transfer function
    current_lag: float
    dt: float
    inertia6: np.ndarray
    stiffness: np.ndarray
    margins: list[AxisMargins] = field(default_factory=list)

    def table(self) -> str:
        lines = [(f'{"axis":6s} {"kp":>11s} {"kd":>11s} {"fc Hz":>7s} {"PM deg":>7s} {"GM+ dB":>7s} '
                  f'{"GM- dB":>7s} {"DM ms":>6s}')]
        for j, m in enumerate(self.margins):
            lines.append(f'{m.axis:6s} {self.kp[j]:11.5g} {self.kd[j]:11.5g} {m.crossover_hz:7.2f} '
                         f'{m.phase_margin_deg:7.1f} {m.gain_margin_upper_db:7.1f} {m.gain_margin_lower_db:7.1f} '
                         f'{1e3 * m.delay_margin_s:6.2f}')
        return '\n'.join(lines)


def _pade(T: float, order: int) -> tuple[np.ndarray, np.ndarray]:
    """Numerator, denominator polynomials (highest power first) of the Pade approximant of exp(-sT)."""
    if T == 0.0:
        return np.array([1.0]), np.array([1.0])
    n = order
    num = np.zeros(n + 1)
    den = np.zeros(n + 1)
    for k in range(n + 1):
        c = math.factorial(2 * n - k) * math.factorial(n) / (math.factorial(2 * n) * math.factorial(k)
                                                            * math.factorial(n - k))
        num[n - k] = c * (-T) ** k
        den[n - k] = c * T ** k
    return num, den


def _axis_poles(M: float, k: float, kp: float, kd: float, tau_d: float, tau_a: float, T: float,
                half: float) -> np.ndarray:
    """Closed-loop poles of one axis with the delays as 3rd-order Pade approximants."""
    pn, pd = _pade(T, 3)
    hn, hd = _pade(half, 1)
    plant_den = np.polymul(np.array([M, 0.0, -k]), np.array([tau_a, 1.0]))
    # C = kp + kd s H / (tau_d s + 1) = (kp (tau_d s + 1) hd + kd s hn) / ((tau_d s + 1) hd)
    c_num = np.polyadd(np.polymul([kp * tau_d, kp], hd), np.polymul([kd, 0.0], hn))
    c_den = np.polymul([tau_d, 1.0], hd)
    char = np.polyadd(np.polymul(np.polymul(plant_den, c_den), pd), np.polymul(c_num, pn))
    return np.roots(char)


def frequency_grid(T: float, dt: float) -> tuple[np.ndarray, ...]:
    """The margins' dense sweep: w (40000,) rad/s, s = j w, and the delays' exp(-s dt/2), exp(-s T) on it (the
    same for every axis of a design, so :func:`design_pd` computes them once)."""
    w = np.logspace(-2, math.log10(20 * math.pi / dt), 40000)
    s = 1j * w
    return w, s, np.exp(-s * (0.5 * dt)), np.exp(-s * T)


def axis_margins(axis: str, M: float, k: float, kp: float, kd: float, tau_d: float, tau_a: float, T: float,
                 dt: float, grid: tuple[np.ndarray, ...] | None = None) -> AxisMargins:
    """Margins of the loop L(s) (``docs/pd_design.md``), from a dense frequency sweep refined by bisection;
    ``grid``: :func:`frequency_grid` of (T, dt), if already computed."""
    half = 0.5 * dt

    def L(w: np.ndarray) -> np.ndarray:
        s = 1j * w
        C = kp + kd * s * np.exp(-s * half) / (tau_d * s + 1.0)
        return C * np.exp(-s * T) / ((tau_a * s + 1.0) * (M * s * s - k))

    w, s, e_half, e_T = grid if grid is not None else frequency_grid(T, dt)
    # L(w) on the grid, its delays taken from the grid (the same operations as L)
    Lw = (kp + kd * s * e_half / (tau_d * s + 1.0)) * e_T / ((tau_a * s + 1.0) * (M * s * s - k))
    mag = np.abs(Lw)
    phase = np.unwrap(np.angle(Lw))
    # gain crossovers: |L| = 1
    pms, wcs, dms = [], [], []
    idx = np.nonzero(np.diff(np.sign(mag - 1.0)) != 0)[0]
    for i in idx:
        lo, hi = w[i], w[i + 1]
        for _ in range(60):
            mid = math.sqrt(lo * hi)
            if (abs(L(np.array([mid]))[0]) - 1.0) * (mag[i] - 1.0) > 0:
                lo = mid
            else:
                hi = mid
        wc = math.sqrt(lo * hi)
        ph = math.degrees(np.angle(L(np.array([wc]))[0]))
        if k < 0 and wc * wc < -k / M and ph > 0:
            # an open-loop stable axis whose |L| rises through 1 below its resonance with the PD's phase lead: L is
            # 180 - ph from -1, and a pure delay must add ph + 180 deg of lag to reach it
            pms.append(180.0 - ph)
            dms.append(math.radians(ph + 180.0) / wc)
        else:
            pms.append((ph + 180.0 + 180.0) % 360.0 - 180.0)
            dms.append(math.radians(pms[-1]) / wc)
        wcs.append(wc)
    if pms:
        j = int(np.argmin(pms))
        pm, wc = pms[j], wcs[j]
    else:
        pm, wc = float('inf'), float('nan')
    # phase crossovers: phase = -180 (mod 360)
    upper, lower = [], []
    ph_rel = (phase + math.pi) / (2 * math.pi)
    cross = np.nonzero(np.floor(ph_rel[:-1]) != np.floor(ph_rel[1:]))[0]
    for i in cross:
        g = 0.5 * (mag[i] + mag[i + 1])
        (upper if g < 1.0 else lower).append(-20 * math.log10(g))
    if k > 0:  # L(0) = -kp/k sits on the negative real axis: the gain may shrink by k/kp at most
        lower.append(-20 * math.log10(kp / k) if kp > 0 else float('inf'))
    gm_up = min(upper) if upper else float('inf')
    gm_lo = max(lower) if lower else float('-inf')
    dm = dms[j] if pms and pm > 0 else 0.0
    poles = _axis_poles(M, k, kp, kd, tau_d, tau_a, T, half)
    stable = bool(np.all(poles.real < 0))
    return AxisMargins(axis, wc / (2 * math.pi) if pms else float('nan'), pm, gm_up, gm_lo, dm, stable)


def design_pd(stiffness: np.ndarray, mass: float, inertia: np.ndarray, *, bandwidth_hz: float, damping: float,
              dt: float, loop_delay: float, current_lag: float, derivative_filter_hz: float,
              min_phase_margin_deg: float = 0.0, min_gain_margin_db: float = 0.0,
              gains: dict | None = None) -> PDDesign:
    """PD gains for the six axes (``docs/pd_design.md``) with their margins; refuses unstable designs.

    Args:
        stiffness: 6x6 K (wrench = K @ dpose), SI.  mass: kg.  inertia: 3x3 kg m^2 (its diagonal is used).
        bandwidth_hz, damping: closed-loop natural frequency (Hz) and damping ratio of the design.
        dt: s control period.  loop_delay: s, sensor latency + amplifier transport delay (the dt/2 of the
            hold is added here).  current_lag: s, amplifier tau.  derivative_filter_hz: derivative filter corner.
        min_phase_margin_deg, min_gain_margin_db: refuse designs below these (upper and lower gain margins).
        gains: optional {'kp': 6 numbers, 'kd': 6 numbers} overriding the formula (still checked).
    Raises:
        UnstableDesignError naming the axis and the failing margin.
    """
    for name, v in (('bandwidth_hz', bandwidth_hz), ('damping', damping), ('dt', dt),
                    ('derivative_filter_hz', derivative_filter_hz)):
        if not (math.isfinite(v) and v > 0):
            raise InputError(f'controller design: {name} must be a positive number, got {v}')
    K = np.asarray(stiffness, dtype=float).reshape(6, 6)
    M6 = np.concatenate([[mass] * 3, np.diag(np.asarray(inertia, dtype=float))])
    kvec = np.diag(K).copy()
    wn = 2 * math.pi * bandwidth_hz
    if gains is None:
        kp = M6 * wn * wn + kvec
        kd = 2.0 * damping * wn * M6
    else:
        kp = np.asarray(gains['kp'], dtype=float).reshape(6)
        kd = np.asarray(gains['kd'], dtype=float).reshape(6)
        if not (np.all(np.isfinite(kp)) and np.all(np.isfinite(kd))):
            raise InputError('controller gains: kp and kd must be 6 finite numbers each')
    tau_d = 1.0 / (2 * math.pi * derivative_filter_hz)
    T = loop_delay + 0.5 * dt
    grid = frequency_grid(T, dt)
    margins = [axis_margins(AXES[j], M6[j], kvec[j], kp[j], kd[j], tau_d, current_lag, T, dt, grid) for j in range(6)]
    for m, kpj, kj in zip(margins, kp, kvec):
        problems = []
        if not m.stable:
            problems.append('closed loop unstable')
        if not m.phase_margin_deg > min_phase_margin_deg:
            problems.append(f'phase margin {m.phase_margin_deg:.1f} deg <= {min_phase_margin_deg:g} deg')
        if not m.gain_margin_upper_db > min_gain_margin_db:
            problems.append(f'upper gain margin {m.gain_margin_upper_db:.1f} dB <= {min_gain_margin_db:g} dB')
        if not m.gain_margin_lower_db < -min_gain_margin_db:
            problems.append(f'lower gain margin {m.gain_margin_lower_db:.1f} dB >= {-min_gain_margin_db:g} dB'
                            + (f' (kp {kpj:.4g} must exceed the magnetic stiffness {kj:.4g})' if kpj <= kj else ''))
        if problems:
            msg = (f'controller design refused, axis {m.axis} (kp {kpj:.4g}, kd {kd[AXES.index(m.axis)]:.4g}, '
                   f'bandwidth {bandwidth_hz:g} Hz, loop delay {1e3 * T:.2f} ms): ' + '; '.join(problems))
            raise UnstableDesignError(msg)
    return PDDesign(kp, kd, tau_d, bandwidth_hz, damping, T, current_lag, dt, M6, K, margins)


def closed_loop_eigenvalues(design: PDDesign, pade_order: int = 3) -> np.ndarray:
    """Eigenvalues of the coupled six-axis continuous closed loop with the full stiffness K.

    States: pose error x (6), rate (6), Pade delay states on each measurement (6 x order), derivative filter
    (6), amplifier lag in wrench space (6; exact when every coil has the same tau and nothing saturates).
    The backward-difference half period of the derivative is folded into the filter constant.
    """
    K, M6, kp, kd = design.stiffness, design.inertia6, design.kp, design.kd
    n = pade_order
    pn, pd = _pade(design.loop_delay, n)
    # controllable canonical form of pn/pd (pd monic after scaling)
    a = pd / pd[0]
    b = pn / pd[0]
    Ap = np.zeros((n, n))
    Ap[0, :] = -a[1:]
    Ap[1:, :-1] = np.eye(n - 1)
    Bp = np.zeros(n)
    Bp[0] = 1.0
    Cp = b[1:] - b[0] * a[1:]
    Dp = b[0]
    tau_d = design.tau_d + 0.5 * design.dt
    tau_a = design.current_lag
    N = 12 + 6 * n + 6 + 6
    A = np.zeros((N, N))
    ix, iv, ip, iz, iw = 0, 6, 12, 12 + 6 * n, 12 + 6 * n + 6
    A[ix:ix + 6, iv:iv + 6] = np.eye(6)
    A[iv:iv + 6, ix:ix + 6] = K / M6[:, None]
    A[iv:iv + 6, iw:iw + 6] = np.diag(1.0 / M6)
    ym = np.zeros((6, N))  # measured pose as a row combination of the states
    for j in range(6):
        sl = slice(ip + n * j, ip + n * (j + 1))
        A[sl, sl] = Ap
        A[sl, ix + j] += Bp
        ym[j, sl] = Cp
        ym[j, ix + j] += Dp
    # derivative filter: z' = (ym - z)/tau_d, d = (ym - z)/tau_d
    dmat = np.zeros((6, N))
    for j in range(6):
        dmat[j] = ym[j] / tau_d
        dmat[j, iz + j] -= 1.0 / tau_d
        A[iz + j] = dmat[j]
    demand = -kp[:, None] * ym - kd[:, None] * dmat
    if tau_a > 0:
        for j in range(6):
            A[iw + j] = demand[j] / tau_a
            A[iw + j, iw + j] -= 1.0 / tau_a
        return np.linalg.eigvals(A)
    # no lag: the wrench follows the demand; drop the lag states
    keep = np.r_[0:iw]
    A2 = A[np.ix_(keep, keep)].copy()
    A2[iv:iv + 6] += (demand[:, keep] / M6[:, None])
    return np.linalg.eigvals(A2)


def filtered_rate(tau_d: float, h: float, d_old, y, y_old) -> tuple[list, list]:
    """Backward difference of the measurement y over h (s) through the first-order filter tau_d (s):
    (rate d, its difference quotient acc); floats or arrays per axis alike (the batch runs the same code)."""
    g = 1.0 / (tau_d + h)
    d = [(tau_d * dj + (yj - oj)) * g for dj, yj, oj in zip(d_old, y, y_old)]
    inv_h = 1.0 / h
    return d, [(dj - oj) * inv_h for dj, oj in zip(d, d_old)]


def pd_wrench(kp, kd, r, y, d, ff) -> list:
    """Wrench demand per axis ``kp (r - y) - kd d + ff`` (N, N m), floats or arrays per axis alike."""
    return [a * (rj - yj) - b * dj + fj for a, rj, yj, b, dj, fj in zip(kp, r, y, kd, d, ff)]


def eq13_period_estimate(inertia6, acc, y, equilibrium, stiffness_terms, scale, w) -> list:
    """Eq. 13 per sample: ``M acc - K (y - r_eq) - B i_cmd`` with ``B i_cmd = scale * w`` (B has full row rank and
    i_cmd = scale B^+ w); ``stiffness_terms`` the (row, column, K) nonzero entries of K.  Floats or arrays."""
    kdy = [0.0] * 6
    for j, q, k in stiffness_terms:
        kdy[j] = kdy[j] + k * (y[q] - equilibrium[q])
    return [m * aj - kj - scale * wj for m, aj, kj, wj in zip(inertia6, acc, kdy, w)]


class PDController(SetpointLaw):
    """The six PD loops, stiffness feed-forward, allocation and the Eq. 13 estimate (a :class:`ControlLaw`).

    Args:
        design: :class:`PDDesign`.  allocator: :class:`Allocator`.  stiffness: 6x6 K.  current_gain: 6 x n_coils B.
        equilibrium: (6,) pose the table was taken at.  dt: s control period.
        operating_range: (6,) half-widths about the equilibrium (m, rad) the setpoint is clamped to.
        feedforward: 'stiffness' (cancel K (r - r_eq)) or 'none'.
    """

    def __init__(self, design: PDDesign, allocator: Allocator, stiffness: np.ndarray, current_gain: np.ndarray,
                 equilibrium: np.ndarray, dt: float, operating_range: np.ndarray,
                 feedforward: str = 'stiffness') -> None:
        if feedforward not in ('stiffness', 'none'):
            raise InputError(f"controller feedforward: expected 'stiffness' or 'none', got {feedforward!r}")
        super().__init__(equilibrium, operating_range)
        self.allocator = allocator
        self.K = np.asarray(stiffness, dtype=float).reshape(6, 6)
        self.B = np.asarray(current_gain, dtype=float).reshape(6, -1)
        self.dt = float(dt)
        self.feedforward = feedforward
        self.set_design(design)
        self._K = tuple(tuple(float(v) for v in row) for row in self.K)
        #: (row, column, value) of K's nonzero entries (the Eq. 13 estimate's stiffness term)
        self.stiffness_terms = tuple((j, q, float(self.K[j, q])) for j in range(6) for q in range(6)
                                     if self.K[j, q] != 0.0)
        self._eq = tuple(float(v) for v in self.equilibrium)
        self.reset()

    def reset(self) -> None:
        """Setpoint back to the equilibrium, filters emptied, queued setpoints dropped."""
        self.reset_setpoint()
        self._d = ZERO6
        self._t_last: float | None = None
        self.last_commands = [0.0] * self.B.shape[1]
        self.last_demand = ZERO6
        self.last_estimate = ZERO6

    def on_setpoint(self, r: Pose6) -> None:
        """The stiffness feed-forward of the new setpoint r."""
        if self.feedforward == 'stiffness':
            dr = [a - b for a, b in zip(r, self._eq)]
            self._ff = tuple(-sum(k * d for k, d in zip(row, dr)) for row in self._K)
        else:
            self._ff = ZERO6

    def set_design(self, design: PDDesign) -> None:
        """New gains from the next step on; filters and setpoint kept, so a run-time gain change does not jump."""
        self.design = design
        self.kp = tuple(float(v) for v in design.kp)
        self.kd = tuple(float(v) for v in design.kd)
        self.inertia6 = tuple(float(v) for v in design.inertia6)

    @property
    def feedforward_wrench(self) -> tuple[float, ...]:
        """(6,) N, N m: the stiffness feed-forward ``-K (r - r_eq)`` of the active setpoint (zeros without)."""
        return self._ff

    def step_tuple(self, t: float, y: tuple[float, ...] | None) -> tuple[list[float], tuple, tuple]:
        """:meth:`step` on tuples of floats (hot loop); ``y`` pose7 (decoded here) or pose6 or None."""
        r = self.update_setpoint(t)
        if y is not None and len(y) == 7:
            y = (y[0], y[1], y[2], *rpy_from_quat_s(y[3], y[4], y[5], y[6]))
        y_last = self.last_measurement
        if y is None:
            y = y_last if y_last is not None else self._eq
            d, acc = self._d, ZERO6
        else:
            if y_last is None:
                d = acc = ZERO6
            else:
                d, acc = filtered_rate(self.design.tau_d, t - self._t_last, self._d, y, y_last)
            self.last_measurement, self._d, self._t_last = y, d, t
        w = pd_wrench(self.kp, self.kd, r, y, d, self._ff)
        cmd = self.allocator.allocate_list(w)
        est = eq13_period_estimate(self.inertia6, acc, y, self._eq, self.stiffness_terms, self.allocator.scale, w)
        self.last_commands, self.last_demand, self.last_estimate = cmd, w, est
        return cmd, w, est

    def step(self, t: float, measurement: np.ndarray | None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """One control period at time t (s) -> (current commands (n_coils,) A, wrench demand (6,), wrench estimate
        (6,)), rig frame, SI.  ``measurement``: (7,) pose7 as the sensor gives it, (6,) pose6, or None (no new
        sample: the last one is held)."""
        cmd, w, est = self.step_tuple(t, checked_measurement(measurement))
        return np.array(cmd), np.array(w), np.array(est)
