"""Six independent PD loops (X, Y, Z, roll, pitch, yaw), their design from classical control, and the margins.

Plant per axis j (from the derivative table, rig frame, about the equilibrium): ``M_j s^2 x = k_j x + w``
with ``M_j`` the mass or the principal moment of inertia, ``k_j = K[j, j]`` the magnetic stiffness (positive =
destabilising: x, y, roll, pitch for the paper's rig; negative = restoring: z; zero: yaw).

Design (:func:`design_pd`), for a stated bandwidth ``wn = 2 pi f_bw`` and damping ``zeta``: place the roots of
``M s^2 + kd s + (kp - k)`` at ``wn, zeta``, i.e. ``kp = M wn^2 + k`` and ``kd = 2 zeta wn M``.  The delays and
lags the loop really has (sensor latency, amplifier transport delay, the half period of the zero-order hold,
the coil current lag, the derivative filter) are not in that formula but are in the margins reported with it:
the loop transfer function

    L(s) = (kp + kd s e^{-s dt/2} / (tau_d s + 1)) e^{-s T} / ((tau_a s + 1)(M s^2 - k)),  T = latency + delay + dt/2

gives the phase margin at the gain crossover, the upper gain margin (by how much the gain may grow) and, for an
open-loop unstable axis, the lower gain margin (by how much it may shrink: at least k/kp), and the delay
margin.  A design whose closed loop (delays as Pade approximants) is unstable, or whose margins fall below the
configured minima, is refused with :class:`~msbs_core.errors.UnstableDesignError` naming the margin.
:func:`closed_loop_eigenvalues` checks the coupled six-axis loop (full K, Pade delays) as well.

Control law (:class:`PDController`), on the measured pose y (derivative on the measurement, so a setpoint step
gives no derivative kick):

    w = kp (r - y) - kd dy/dt - K (r - r_eq)        (last term: feed-forward of the known stiffness, optional)
    dy/dt: backward difference through a first-order filter, tau_d dd/dt = dy/dt - d

Without the feed-forward a PD loop on a magnetically stiff axis settles at ``kp/(kp - k)`` of the step (about
2 % off in x, 6 % in pitch for the paper's rig); with it the steady state is exact when K is right.
The wrench demand is allocated to the coils by :class:`~msbs_core.control.allocation.Allocator`.

Attitude encoding at the controller's interfaces: the measurement and the setpoint arrive the way messages carry
a pose (geometry_msgs/Pose): position (3,) m and unit quaternion (4,) [x, y, z, w], a 7-vector, decoded once
here to roll-pitch-yaw (:func:`decode_pose`, REP 103 fixed axes).  A 6-vector (x, y, z, roll, pitch, yaw) is
taken as already decoded.  The in-process simulation encodes its schedule's setpoints with :func:`encode_pose`
(the function a ROS driver's PoseStamped uses), so the in-process loop and the ROS graph feed the loops the
very same floats.

The controller also returns a per-sample Eq. 13 estimate of the external wrench,
``M d2y/dt2 - (K (y - r_eq) + B i_cmd)`` (M: mass / principal inertia, rig axes): noisy per sample, meaningful as a
mean (see experiments).
"""
from __future__ import annotations

import logging
import math
from dataclasses import dataclass, field

import numpy as np

from msbs_core import units
from msbs_core.components.rotation import quat_from_rpy, rpy_from_quat_s
from msbs_core.control.allocation import Allocator
from msbs_core.errors import InputError, UnstableDesignError

log = logging.getLogger(__name__)

AXES = units.POSE_NAMES


def encode_pose(pose6) -> np.ndarray:
    """pose6 (6,) x, y, z (m), roll, pitch, yaw (rad) -> (7,) position and unit quaternion [x, y, z, w]."""
    p = np.asarray(pose6, dtype=float).reshape(6)
    return np.concatenate([p[:3], quat_from_rpy(float(p[3]), float(p[4]), float(p[5]))])


def decode_pose(pose) -> tuple[float, ...]:
    """(7,) position + quaternion [x, y, z, w] -> pose6 tuple (x, y, z, roll, pitch, yaw); a (6,) passes as is."""
    if len(pose) == 7:
        return (pose[0], pose[1], pose[2], *rpy_from_quat_s(pose[3], pose[4], pose[5], pose[6]))
    return tuple(pose)


def checked_measurement(measurement) -> tuple[float, ...] | None:
    """A measurement as every controller's ``step`` takes it: (7,) position + quaternion as the sensor gives it or
    (6,) pose6, finite (InputError otherwise), as a tuple of floats; None (no new sample) passes through."""
    if measurement is None:
        return None
    m = np.asarray(measurement, dtype=float).ravel()
    if m.size not in (6, 7) or not np.all(np.isfinite(m)):
        raise InputError(f'controller measurement: expected 7 (position, quaternion) or 6 (pose6) finite '
                         f'values, got {m.tolist()}')
    return tuple(m.tolist())


def checked_setpoint(pose, equilibrium: np.ndarray, operating_range: np.ndarray) -> np.ndarray:
    """A setpoint as every controller takes it: (6,) m, rad or (7,) position + unit quaternion (decoded with
    :func:`decode_pose`).  InputError if it is not 6/7 finite numbers or the quaternion is not a unit one; clamped,
    with a warning, to ``equilibrium +- operating_range``.  Returns pose6 (6,)."""
    try:
        r = np.asarray(pose, dtype=float).ravel()
        if r.size not in (6, 7):
            raise ValueError
    except (TypeError, ValueError):
        raise InputError(f'setpoint: expected 6 numbers (x, y, z, roll, pitch, yaw) or 7 (position, '
                         f'quaternion x, y, z, w), got {pose!r}') from None
    if not np.all(np.isfinite(r)):
        raise InputError(f'setpoint: every value must be finite, got {r.tolist()}')
    if r.size == 7:
        norm = math.sqrt(sum(v * v for v in r[3:].tolist()))
        if abs(norm - 1.0) > 1e-6:
            raise InputError(f'setpoint: quaternion {r[3:].tolist()} has norm {norm:.9f}; expected a unit one')
        r = np.array(decode_pose(r.tolist()))
    lo = equilibrium - operating_range
    hi = equilibrium + operating_range
    clamped = np.clip(r, lo, hi)
    if np.any(clamped != r):
        bad = [f'{AXES[j]}={r[j]:.6g} -> {clamped[j]:.6g}' for j in range(6) if clamped[j] != r[j]]
        log.warning('setpoint outside the operating range (equilibrium +- %s), clamped: %s',
                    np.asarray(operating_range).tolist(), ', '.join(bad))
    return clamped


@dataclass(frozen=True)
class AxisMargins:
    """Classical margins of one loop (see the module docstring)."""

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
    loop_delay: float  #: T of the module docstring, s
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


def axis_margins(axis: str, M: float, k: float, kp: float, kd: float, tau_d: float, tau_a: float, T: float,
                 dt: float) -> AxisMargins:
    """Margins of the loop L(s) of the module docstring, from a dense frequency sweep refined by bisection."""
    half = 0.5 * dt

    def L(w: np.ndarray) -> np.ndarray:
        s = 1j * w
        C = kp + kd * s * np.exp(-s * half) / (tau_d * s + 1.0)
        return C * np.exp(-s * T) / ((tau_a * s + 1.0) * (M * s * s - k))

    w = np.logspace(-2, math.log10(20 * math.pi / dt), 40000)
    Lw = L(w)
    mag = np.abs(Lw)
    phase = np.unwrap(np.angle(Lw))
    # gain crossovers: |L| = 1
    pms, wcs = [], []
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
        pms.append((ph + 180.0 + 180.0) % 360.0 - 180.0)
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
    dm = math.radians(pm) / wc if pms and pm > 0 else 0.0
    poles = _axis_poles(M, k, kp, kd, tau_d, tau_a, T, half)
    stable = bool(np.all(poles.real < 0))
    return AxisMargins(axis, wc / (2 * math.pi) if pms else float('nan'), pm, gm_up, gm_lo, dm, stable)


def design_pd(stiffness: np.ndarray, mass: float, inertia: np.ndarray, *, bandwidth_hz: float, damping: float,
              dt: float, loop_delay: float, current_lag: float, derivative_filter_hz: float,
              min_phase_margin_deg: float = 0.0, min_gain_margin_db: float = 0.0,
              gains: dict | None = None) -> PDDesign:
    """PD gains for the six axes (see the module docstring) with their margins; refuses unstable designs.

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
    margins = [axis_margins(AXES[j], M6[j], kvec[j], kp[j], kd[j], tau_d, current_lag, T, dt) for j in range(6)]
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


class SetpointQueue:
    """Time-stamped setpoint commands shared by every control law: ``set_setpoint`` queues one (checked and
    clamped by the law's ``clamp_setpoint``) in effective-time order, ties in arrival order; the law's step
    applies every command due at its time.  Needs ``self._pending`` (list) and ``self._seq`` (int)."""

    _pending: list
    _seq: int

    def set_setpoint(self, pose: np.ndarray, effective_time: float = 0.0) -> None:
        """Queue a setpoint ((6,) or (7,), see ``clamp_setpoint``) effective from ``effective_time`` (s);
        applied by the first step at or after it."""
        if not math.isfinite(effective_time):
            raise InputError(f'setpoint effective_time: expected a finite time, got {effective_time}')
        r = self.clamp_setpoint(pose)  # type: ignore[attr-defined]
        self._pending.append((float(effective_time), self._seq, tuple(float(v) for v in r)))
        self._seq += 1
        self._pending.sort()


class PDController(SetpointQueue):
    """The six PD loops, stiffness feed-forward, allocation and the Eq. 13 estimate (see the module docstring).

    Args:
        design: :class:`PDDesign`.  allocator: :class:`Allocator`.  stiffness: 6x6 K.  current_gain: 6x8 B.
        equilibrium: (6,) pose the table was taken at.  dt: s control period.
        operating_range: (6,) half-widths about the equilibrium (m, rad) the setpoint is clamped to.
        feedforward: 'stiffness' (cancel K (r - r_eq)) or 'none'.
    """

    def __init__(self, design: PDDesign, allocator: Allocator, stiffness: np.ndarray, current_gain: np.ndarray,
                 equilibrium: np.ndarray, dt: float, operating_range: np.ndarray,
                 feedforward: str = 'stiffness') -> None:
        if feedforward not in ('stiffness', 'none'):
            raise InputError(f"controller feedforward: expected 'stiffness' or 'none', got {feedforward!r}")
        self.design = design
        self.allocator = allocator
        self.K = np.asarray(stiffness, dtype=float).reshape(6, 6)
        self.B = np.asarray(current_gain, dtype=float).reshape(6, 8)
        self.equilibrium = np.asarray(equilibrium, dtype=float).reshape(6)
        self.dt = float(dt)
        self.operating_range = np.asarray(operating_range, dtype=float).reshape(6)
        self.feedforward = feedforward
        self._kp = tuple(float(v) for v in design.kp)
        self._kd = tuple(float(v) for v in design.kd)
        self._M = tuple(float(v) for v in design.inertia6)
        self._K = tuple(tuple(float(v) for v in row) for row in self.K)
        self._K_nz = tuple((j, q, float(self.K[j, q])) for j in range(6) for q in range(6) if self.K[j, q] != 0.0)
        self._eq = tuple(float(v) for v in self.equilibrium)
        self._pending: list[tuple[float, int, tuple[float, ...]]] = []
        self._seq = 0
        self.reset()

    def reset(self) -> None:
        """Setpoint back to the equilibrium, filters emptied, queued setpoints dropped."""
        self._set_active(self._eq)
        self._pending.clear()
        self._y: tuple[float, ...] | None = None
        self._d = (0.0,) * 6
        self._t_last: float | None = None
        self.last_commands = [0.0] * 8
        self.last_demand = (0.0,) * 6
        self.last_estimate = (0.0,) * 6

    def _set_active(self, r: tuple[float, ...]) -> None:
        self._r = r
        if self.feedforward == 'stiffness':
            dr = [a - b for a, b in zip(r, self._eq)]
            self._ff = tuple(-sum(k * d for k, d in zip(row, dr)) for row in self._K)
        else:
            self._ff = (0.0,) * 6

    def set_design(self, design: PDDesign) -> None:
        """New gains from the next step on; filters and setpoint kept, so a run-time gain change does not jump."""
        self.design = design
        self._kp = tuple(float(v) for v in design.kp)
        self._kd = tuple(float(v) for v in design.kd)

    @property
    def setpoint(self) -> np.ndarray:
        return np.array(self._r)

    def clamp_setpoint(self, pose: np.ndarray) -> np.ndarray:
        """Validate a setpoint, (6,) m, rad or (7,) position + unit quaternion (decoded, see the module
        docstring): InputError if not finite; clamped (with a warning) to the range; returns pose6 (6,)."""
        return checked_setpoint(pose, self.equilibrium, self.operating_range)

    def step_tuple(self, t: float, y: tuple[float, ...] | None) -> tuple[list[float], tuple, tuple]:
        """:meth:`step` on tuples of floats (hot loop); ``y`` pose7 (decoded here) or pose6 or None."""
        pending = self._pending
        while pending and pending[0][0] <= t + 1e-9:
            self._set_active(pending.pop(0)[2])
        r, kp, kd, ff = self._r, self._kp, self._kd, self._ff
        if y is not None and len(y) == 7:
            y = (y[0], y[1], y[2], *rpy_from_quat_s(y[3], y[4], y[5], y[6]))
        if y is None:
            y = self._y if self._y is not None else self._eq
            d = self._d
            acc = (0.0,) * 6
        else:
            if self._y is None:
                d = acc = (0.0,) * 6
            else:
                h = t - self._t_last
                td = self.design.tau_d
                g = 1.0 / (td + h)
                d_old, y_old = self._d, self._y
                d = [(td * dj + (yj - oj)) * g for dj, yj, oj in zip(d_old, y, y_old)]
                inv_h = 1.0 / h
                acc = [(dj - oj) * inv_h for dj, oj in zip(d, d_old)]
            self._y, self._d, self._t_last = y, d, t
        w = [a * (rj - yj) - b * dj + fj for a, rj, yj, b, dj, fj in zip(kp, r, y, kd, d, ff)]
        cmd = self.allocator.allocate_list(w)
        # B @ i_cmd = scale * w exactly in exact arithmetic (B has full row rank, i_cmd = scale * B^+ w), so the
        # estimate uses that instead of an 8-term sum per axis; K @ (y - r_eq) runs over K's nonzero entries.
        scale = self.allocator.scale
        eq = self._eq
        kdy = [0.0] * 6
        for j, q, k in self._K_nz:
            kdy[j] += k * (y[q] - eq[q])
        est = [m * aj - kj - scale * wj for m, aj, kj, wj in zip(self._M, acc, kdy, w)]
        self.last_commands, self.last_demand, self.last_estimate = cmd, w, est
        return cmd, w, est

    def step(self, t: float, measurement: np.ndarray | None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """One control period at time t (s) -> (current commands (8,) A, wrench demand (6,), wrench estimate
        (6,)), rig frame, SI.  ``measurement``: (7,) position + quaternion as the sensor gives it, (6,) pose6, or
        None (no new sample: the last one is held)."""
        cmd, w, est = self.step_tuple(t, checked_measurement(measurement))
        return np.array(cmd), np.array(w), np.array(est)
