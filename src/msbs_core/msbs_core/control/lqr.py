"""Full-state LQR with a steady-state Kalman filter (LQG) on the delay-augmented linear model of the loop.

Discrete model of one control period (the full 6x6 stiffness K, amplifier transport delay and current lag,
sensor latency, a constant external wrench as a disturbance state); ``scipy.linalg.solve_discrete_are`` for the
regulator (Bryson weights) and the filter.  Model, state layout and control law: ``docs/lqg_design.md``.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from msbs_core import units
from msbs_core.control.allocation import Allocator
from msbs_core.control.law import Pose6, SetpointLaw, checked_measurement, decode_pose
from msbs_core.errors import InputError, UnstableDesignError

AXES = units.POSE_NAMES

#: Bryson weights: errors (m, rad), rates (m/s, rad/s), wrench (N, N m) a design treats as "one unit" of cost
DEFAULT_POSE_SCALE = (2.0e-5, 2.0e-5, 2.0e-5, 3.5e-4, 3.5e-4, 3.5e-4)
DEFAULT_RATE_SCALE = (2.0e-3, 2.0e-3, 2.0e-3, 3.5e-2, 3.5e-2, 3.5e-2)
DEFAULT_WRENCH_SCALE = (1.0, 1.0, 1.0, 0.02, 0.02, 0.02)
#: filter process noise per period: rate (m/s, rad/s) and disturbance random walk (N, N m)
DEFAULT_RATE_NOISE = (1.0e-5, 1.0e-5, 1.0e-5, 2.0e-4, 2.0e-4, 2.0e-4)
DEFAULT_DISTURBANCE_NOISE = (2.0e-3, 2.0e-3, 2.0e-3, 4.0e-5, 4.0e-5, 4.0e-5)


@dataclass(frozen=True)
class LQGDesign:
    """Matrices of the discrete design (``docs/lqg_design.md``); index slices name the state blocks."""

    A: np.ndarray  #: (N, N) transition
    B: np.ndarray  #: (N, 6) input (wrench demand)
    C: np.ndarray  #: (6, N) measurement
    F: np.ndarray  #: (6, N) regulator gain (zero on the disturbance block)
    Kf: np.ndarray  #: (N, 6) filter gain
    n_delay: int
    n_latency: int
    dt: float
    poles: np.ndarray  #: closed-loop poles (regulator and filter), |p| < 1
    blocks: dict  #: name -> slice of the state vector

    def table(self) -> str:
        r = np.abs(self.poles)
        return (f'LQG: {self.A.shape[0]} states (delay {self.n_delay}, latency {self.n_latency} periods), '
                f'slowest pole |p| = {r.max():.5f} (time constant {-self.dt / math.log(r.max()) * 1e3:.1f} ms)')


def _double_integrator_zoh(K: np.ndarray, M6: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """Exact ZOH of [z, v]' = [[0, I], [M^-1 K, 0]] [z, v] + [0; M^-1] u over dt -> (Phi 12x12, Gamma 12x6)."""
    Ac = np.zeros((12, 12))
    Ac[:6, 6:] = np.eye(6)
    Ac[6:, :6] = K / M6[:, None]
    Bc = np.zeros((12, 6))
    Bc[6:, :] = np.diag(1.0 / M6)
    big = np.zeros((18, 18))
    big[:12, :12] = Ac * dt
    big[:12, 12:] = Bc * dt
    import scipy.linalg  # here, not at import: `msbs sim` with the PD law starts without scipy.linalg

    E = scipy.linalg.expm(big)
    return E[:12, :12], E[:12, 12:]


def delay_augmented_model(K: np.ndarray, M6: np.ndarray, dt: float, n: int, L: int, current_lag: float
                          ) -> tuple[np.ndarray, np.ndarray, np.ndarray, dict]:
    """The discrete model of one control period (``docs/lqg_design.md``): stiffness K (6, 6) SI, masses and
    principal inertias M6 (6,), dt (s), n periods of amplifier delay, L of sensor latency, current lag (s)
    -> (A (N, N), B (N, 6), C (6, N), state blocks: name -> slice or list of slices)."""
    a = math.exp(-dt / current_lag) if current_lag > 0 else 0.0
    Phi, Gam = _double_integrator_zoh(K, M6, dt)
    iz, iv, iwa = slice(0, 6), slice(6, 12), slice(12, 18)
    ibuf = [slice(18 + 6 * j, 24 + 6 * j) for j in range(n)]  # w_{k-1} .. w_{k-n}
    o = 18 + 6 * n
    ihist = [slice(o + 6 * j, o + 6 + 6 * j) for j in range(L)]  # z_{k-1} .. z_{k-L}
    idist = slice(o + 6 * L, o + 6 * L + 6)
    N = idist.stop
    I6 = np.eye(6)
    # wa_k = a wa_{k-1} + (1 - a) w_{k-n}  (as rows over s_k and the input w_k)
    wa_s = np.zeros((6, N))
    wa_s[:, iwa] = a * I6
    wa_u = np.zeros((6, 6))
    if n == 0:
        wa_u = (1.0 - a) * I6
    else:
        wa_s[:, ibuf[n - 1]] += (1.0 - a) * I6
    A = np.zeros((N, N))
    Bu = np.zeros((N, 6))
    zv = np.zeros((12, N))
    zv[:, :12] = Phi
    A[:12] = zv + Gam @ (wa_s + _sel(idist, N))
    Bu[:12] = Gam @ wa_u
    A[iwa] = wa_s
    Bu[iwa] = wa_u
    if n:
        Bu[ibuf[0]] = I6
        for j in range(1, n):
            A[ibuf[j], ibuf[j - 1]] = I6
    if L:
        A[ihist[0], iz] = I6
        for j in range(1, L):
            A[ihist[j], ihist[j - 1]] = I6
    A[idist, idist] = I6
    C = np.zeros((6, N))
    C[:, ihist[L - 1] if L else iz] = I6
    blocks = {'z': iz, 'v': iv, 'wa': iwa, 'buffer': ibuf, 'history': ihist, 'disturbance': idist}
    return A, Bu, C, blocks


def design_lqg(stiffness: np.ndarray, mass: float, inertia: np.ndarray, *, dt: float, delay_periods: int,
               latency_periods: int, current_lag: float, noise_std: np.ndarray, resolution: np.ndarray,
               pose_scale=DEFAULT_POSE_SCALE, rate_scale=DEFAULT_RATE_SCALE, wrench_scale=DEFAULT_WRENCH_SCALE,
               rate_noise=DEFAULT_RATE_NOISE, disturbance_noise=DEFAULT_DISTURBANCE_NOISE) -> LQGDesign:
    """The LQG design of ``docs/lqg_design.md``.

    Args:
        stiffness: 6x6 K (wrench = K @ dpose), SI.  mass: kg.  inertia: 3x3 kg m^2 (its diagonal is used).
        dt: s control period.  delay_periods: amplifier transport delay n.  latency_periods: sensor latency L.
        current_lag: s amplifier tau (0: none).  noise_std, resolution: (6,) sensor noise and quantisation.
        pose_scale, rate_scale, wrench_scale: (6,) Bryson scales of the regulator.
        rate_noise, disturbance_noise: (6,) per-period process noise of the filter.
    Raises:
        UnstableDesignError if a Riccati equation has no stabilising solution or a closed-loop pole has |p| >= 1.
    """
    import scipy.linalg

    if not (math.isfinite(dt) and dt > 0):
        raise InputError(f'LQG design: dt must be a positive number of seconds, got {dt}')
    if delay_periods < 0 or latency_periods < 0:
        raise InputError(f'LQG design: delays must be >= 0 periods, got {delay_periods}, {latency_periods}')
    K = np.asarray(stiffness, dtype=float).reshape(6, 6)
    M6 = np.concatenate([[mass] * 3, np.diag(np.asarray(inertia, dtype=float))])
    n, L = int(delay_periods), int(latency_periods)
    A, Bu, C, blocks = delay_augmented_model(K, M6, dt, n, L, current_lag)
    iz, iv, idist = blocks['z'], blocks['v'], blocks['disturbance']
    N = A.shape[0]
    # regulator on everything but the (uncontrollable) disturbance
    m = idist.start
    Ar, Br = A[:m, :m], Bu[:m]
    Q = np.zeros((m, m))
    Q[iz, iz] = np.diag(1.0 / np.asarray(pose_scale, dtype=float) ** 2)
    Q[iv, iv] = np.diag(1.0 / np.asarray(rate_scale, dtype=float) ** 2)
    R = np.diag(1.0 / np.asarray(wrench_scale, dtype=float) ** 2)
    try:
        P = scipy.linalg.solve_discrete_are(Ar, Br, Q, R)
        F = np.zeros((6, N))
        F[:, :m] = np.linalg.solve(R + Br.T @ P @ Br, Br.T @ P @ Ar)
        Qn = np.zeros((N, N))
        Qn[iv, iv] = np.diag(np.asarray(rate_noise, dtype=float) ** 2)
        Qn[idist, idist] = np.diag(np.asarray(disturbance_noise, dtype=float) ** 2)
        # the wrench and history states are exact copies: a tiny noise keeps the filter Riccati well posed
        Qn[:idist.start, :idist.start] += np.eye(idist.start) * 1e-18
        Rn = np.diag(np.asarray(noise_std, dtype=float) ** 2 + np.asarray(resolution, dtype=float) ** 2 / 12.0
                     + 1e-16)
        Pf = scipy.linalg.solve_discrete_are(A.T, C.T, Qn, Rn)
    except (np.linalg.LinAlgError, ValueError) as exc:
        raise UnstableDesignError(f'LQG design refused: no stabilising Riccati solution ({exc})') from None
    Kf = Pf @ C.T @ np.linalg.inv(C @ Pf @ C.T + Rn)
    reg = np.linalg.eigvals(Ar - Br @ F[:, :m])
    est = np.linalg.eigvals(A - Kf @ C @ A)
    poles = np.concatenate([reg, est])
    worst = float(np.max(np.abs(poles)))
    if not worst < 1.0:
        raise UnstableDesignError(f'LQG design refused: closed-loop pole |p| = {worst:.6f} >= 1 (unstable)')
    return LQGDesign(A, Bu, C, F, Kf, n, L, dt, poles, blocks)


def _sel(block: slice, N: int) -> np.ndarray:
    S = np.zeros((6, N))
    S[:, block] = np.eye(6)
    return S


class LQGController(SetpointLaw):
    """The LQG control law (``docs/lqg_design.md``), a :class:`~msbs_core.control.law.ControlLaw`.

    Args:
        design: :class:`LQGDesign`.  allocator: :class:`Allocator`.  stiffness: 6x6 K.  equilibrium: (6,).
        operating_range: (6,) half-widths about the equilibrium the setpoint is clamped to (m, rad).
    """

    def __init__(self, design: LQGDesign, allocator: Allocator, stiffness: np.ndarray, equilibrium: np.ndarray,
                 operating_range: np.ndarray) -> None:
        super().__init__(equilibrium, operating_range)
        self.design = design
        self.allocator = allocator
        self.K = np.asarray(stiffness, dtype=float).reshape(6, 6)
        self.dt = design.dt
        b = design.blocks
        # s*(r, w_ss) = S_r (r - r_eq) + S_w w_ss
        N = design.A.shape[0]
        self._Sr = _sel(b['z'], N).T.copy()
        for h in b['history']:
            self._Sr[h] = np.eye(6)
        self._Sw = _sel(b['wa'], N).T.copy()
        for w in b['buffer']:
            self._Sw[w] = np.eye(6)
        self.reset()

    def reset(self) -> None:
        """Setpoint back to the equilibrium, the estimate to rest at the equilibrium, queued setpoints dropped."""
        self._s = np.zeros(self.design.A.shape[0])
        self._u_prev = np.zeros(6)
        self._started = False
        self.reset_setpoint()
        self.last_commands = [0.0] * self.allocator.n_coils
        self.last_demand = (0.0,) * 6
        self.last_estimate = (0.0,) * 6

    @property
    def setpoint_offset(self) -> np.ndarray:
        """(6,) m, rad: the active setpoint minus the equilibrium."""
        return self._dr

    @property
    def feedforward_wrench(self) -> np.ndarray:
        """(6,) N, N m: the stiffness feed-forward ``-K (r - r_eq)`` of the active setpoint."""
        return self._ff

    @property
    def stationary_selectors(self) -> tuple[np.ndarray, np.ndarray]:
        """(S_r, S_w), each (N, 6): the stationary state of a setpoint offset and a steady wrench,
        ``s* = S_r (r - r_eq) + S_w w_ss`` (``docs/lqg_design.md``)."""
        return self._Sr, self._Sw

    def on_setpoint(self, r: Pose6) -> None:
        """The stationary offset of the new setpoint r and its stiffness feed-forward."""
        self._dr = np.array(r) - self.equilibrium
        self._ff = -self.K @ self._dr

    def step_tuple(self, t: float, y: tuple[float, ...] | None) -> tuple[list[float], tuple, tuple]:
        """One control period at t (s) with the measured pose y ((7,) position + quaternion or (6,) pose6) or None
        (no new sample: predict only)
        -> (current commands (n_coils,) A, wrench demand (6,), estimated external wrench (6,))."""
        self.update_setpoint(t)
        d = self.design
        if self._started:
            s = d.A @ self._s + d.B @ self._u_prev  # predict
        else:
            s = self._s
            self._started = True
        if y is not None:
            y = self.last_measurement = decode_pose(y)
            innov = np.asarray(y, dtype=float) - self.equilibrium - d.C @ s
            s = s + d.Kf @ innov
        d_hat = s[d.blocks['disturbance']]
        w_ss = self._ff - d_hat
        target = self._Sr @ self._dr + self._Sw @ w_ss
        w = w_ss - d.F @ (s - target)
        cmd = self.allocator.allocate_list(tuple(float(v) for v in w))
        self._u_prev = w * self.allocator.scale  # what the coils will really produce (uniform scaling)
        self._s = s
        w_t, est = tuple(float(v) for v in w), tuple(float(v) for v in d_hat)
        self.last_commands, self.last_demand, self.last_estimate = cmd, w_t, est
        return cmd, w_t, est

    def step(self, t: float, measurement: np.ndarray | None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """:meth:`step_tuple` on arrays (InputError on a non-finite measurement)."""
        cmd, w, est = self.step_tuple(t, checked_measurement(measurement))
        return np.array(cmd), np.array(w), np.array(est)
