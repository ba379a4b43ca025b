"""`msbs design`: what a rig can do and what it costs, at its operating point and over its experiments.

Sections (each a function of a :class:`Design`; names as in ``msbs design --json``, ``docs/design.md``):

- :func:`authority`: singular values and condition number of B (6 x n_coils, wrench per ampere; moments scaled by
  0.1 m so forces and moments compare), the largest force/moment along each axis with the other five held at zero
  and every coil within its limit (a linear programme, ``scipy.optimize.linprog``), and that over the operating
  range (one pose coordinate at a time, from the coil model).
- :func:`holding`: currents and I^2 R per coil holding a steady external load (the controller's minimum-norm
  allocation at the setpoint, so K dpose = 0), a drag sweep, and the capacity: the load along each axis at which
  the first coil reaches its limit.
- :func:`dynamic`: the closed-loop step and drag experiments: RMS/peak current per coil, voltage
  ``V = R i + L di/dt`` (exact per period, :func:`~msbs_core.components.amplifier.coil_voltages`), supply power
  ``sum V i``, energy, heat ``sum R i^2 dt`` per coil; and the step RMSE.
- :func:`stability`: the open-loop poles (Earnshaw: some are unstable), the PD gains and margins per axis.
"""
from __future__ import annotations

import math
import tempfile
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import yaml
from scipy.optimize import linprog

from msbs_core import units
from msbs_core.components.amplifier import coil_voltages
from msbs_core.control.allocation import WRENCH_NAMES, check_controllable
from msbs_core.design import keys
from msbs_core.errors import MsbsError
from msbs_core.paths import default_rig_file
from msbs_core.rig.model import Rig, rotation_from_pose6
from msbs_core.rig.rig_file import parse_rig
from msbs_core.sim import experiments as ex
from msbs_core.sim.builders import current_limit
from msbs_core.sim.run_config import RunConfig, load_run_config
from msbs_core.sim.simulation import Simulation, Trajectory

POSE = units.POSE_NAMES
MOMENT_ARM = 0.1  #: m, moments are divided by this to compare with forces in the condition number
MAP_POINTS = 5  #: poses per pose coordinate across the operating range in the authority map


class DesignFailed(MsbsError):
    """A design that cannot be evaluated (touchdown in an experiment, a diverged run): the reason is the message."""


@dataclass
class Design:
    """One design: a rig file with key overrides, a run configuration with overrides, a force model and a seed.

    ``rig_values``/``config_values``: {key: value} (:mod:`msbs_core.design.keys`); ``rig_add``: values added to
    the file's (tolerances).
    """

    rig_file: str | None = None
    config_file: str | None = None
    rig_values: dict = field(default_factory=dict)
    rig_add: dict = field(default_factory=dict)
    config_values: dict = field(default_factory=dict)
    model: str = 'linear'
    seed: int = 0
    engine: str = 'kernel'  #: closed-loop runs: 'kernel' (compiled) or 'python' (the reference)


class Built:
    """The rig and run configuration of a :class:`Design`, built once (a varied rig is written to ``folder``)."""

    def __init__(self, design: Design, folder: str) -> None:
        path = design.rig_file or str(default_rig_file())
        if design.rig_values or design.rig_add:
            doc = keys.load_rig_doc(path)
            for k, v in design.rig_values.items():
                keys.apply_rig_key(doc, k, float(v))
            for k, v in design.rig_add.items():
                keys.apply_rig_key(doc, k, float(v), add=True)
            name = Path(folder) / 'rig.yaml'
            name.write_text(yaml.dump(doc, Dumper=getattr(yaml, 'CSafeDumper', yaml.SafeDumper)))  # libyaml's emitter
            path = str(name)
            parse_rig(doc, f'{design.rig_file or default_rig_file()} with {design.rig_values or design.rig_add}')
        overrides: dict = {'plant': {'rig_file': path, 'table': 'rig', 'model': design.model}}
        for k, v in design.config_values.items():
            overrides = keys.merge(overrides, keys.config_override(k, v))
        self.config: RunConfig = load_run_config(design.config_file, overrides)
        self.design = design
        self.sim = Simulation(self.config, seed=design.seed, model=design.model, engine=design.engine)
        self.rig: Rig = self.sim.spec.rig
        self.spec = self.sim.spec
        self.limit = current_limit(self.config)
        coils = self.rig.spec.coils
        self.resistance = None if any(c.resistance is None for c in coils) else np.array([c.resistance for c in coils])
        self.inductance = None if any(c.inductance is None for c in coils) else np.array([c.inductance for c in coils])
        check_controllable(self.spec.table.current_gain, self.rig.spec.path)

    @property
    def names(self) -> tuple[str, ...]:
        return self.rig.coil_names


def _per_axis(values) -> dict:
    return {k: float(v) for k, v in zip(WRENCH_NAMES, values, strict=True)}


def lp_authority(B: np.ndarray, low: np.ndarray, high: np.ndarray) -> np.ndarray:
    """(6, 2) the most negative and most positive value of each wrench component with the other five at zero and
    low <= i <= high per coil (A): ``linprog`` (HiGHS) on ``max +-B[j] i`` subject to ``B[others] i = 0``."""
    out = np.zeros((6, 2))
    for j in range(6):
        others = [q for q in range(6) if q != j]
        for s, sign in enumerate((-1.0, 1.0)):
            res = linprog(-sign * B[j], A_eq=B[others], b_eq=np.zeros(5), bounds=list(zip(low, high, strict=True)),
                          method='highs')
            out[j, s] = sign * -res.fun if res.status == 0 else 0.0
    return out


def authority(b: Built, with_map: bool = True) -> dict:
    """Singular values, condition number, LP authority per axis (and over the operating range)."""
    B = b.spec.table.current_gain
    scale = np.array([1.0] * 3 + [1.0 / MOMENT_ARM] * 3)
    sv = np.linalg.svd(B * scale[:, None], compute_uv=False)
    bias = b.spec.bias if b.spec.bias is not None else np.zeros(B.shape[1])
    low, high = -b.limit - bias, b.limit - bias
    lp = lp_authority(B, low, high)
    out = {'authority': _per_axis(np.minimum(-lp[:, 0], lp[:, 1])),
           'authority_negative': _per_axis(lp[:, 0]), 'authority_positive': _per_axis(lp[:, 1]),
           'singular_values': [float(v) for v in sv], 'condition_number': float(sv[0] / sv[-1])}
    if with_map:
        rng = np.array(b.config.vector('control.operating_range'))
        offsets = np.linspace(-1.0, 1.0, MAP_POINTS)
        eq = b.spec.equilibrium
        values = {}
        for q in range(6):
            rows = []
            for f in offsets:
                p = eq.copy()
                p[q] += f * rng[q]
                g, _ = b.rig.wrench_parts(p[:3], rotation_from_pose6(p))
                a = lp_authority(g, low, high)
                rows.append(np.minimum(-a[:, 0], a[:, 1]).tolist())
            values[POSE[q]] = rows
        worst = np.min(np.array([values[p] for p in POSE]).reshape(-1, 6), axis=0)
        out['authority_map'] = {'offsets': (offsets[:, None] * rng[None, :]).T.tolist(), 'pose': list(POSE),
                                'wrench': list(WRENCH_NAMES), 'values': values,
                                'note': 'values[pose][k]: authority (fx..mz) with that coordinate at offsets[pose][k]'}
        out['authority_map_min'] = _per_axis(worst)
    return out


def holding_currents(b: Built, load: np.ndarray) -> np.ndarray:
    """(n_coils,) A holding a steady external load (6,) N, N m at the setpoint: bias + B^+ (-load)."""
    bias = b.spec.bias if b.spec.bias is not None else 0.0
    return bias + np.linalg.pinv(b.spec.table.current_gain) @ (-np.asarray(load, float))


def holding(b: Built, load: np.ndarray | None = None, drag_max: float | None = None, points: int = 21) -> dict:
    """Currents, I^2 R per coil at ``load`` (default 1 N of drag along +x), a drag sweep to ``drag_max`` (default
    the x capacity) and the capacity per axis (both signs; ``capacity`` is the smaller)."""
    pinv = np.linalg.pinv(b.spec.table.current_gain)
    bias = b.spec.bias if b.spec.bias is not None else np.zeros(pinv.shape[0])
    cap = np.zeros((6, 2))
    for j in range(6):
        for s, sign in enumerate((-1.0, 1.0)):
            d = pinv @ (-sign * np.eye(6)[j])  # currents per unit load
            with np.errstate(divide='ignore'):
                room = np.where(d > 0, (b.limit - bias) / d, np.where(d < 0, (-b.limit - bias) / d, np.inf))
            cap[j, s] = sign * float(np.min(room))
    load = np.array([1.0, 0, 0, 0, 0, 0]) if load is None else np.asarray(load, float)
    i = holding_currents(b, load)
    out: dict = {'capacity': _per_axis(np.minimum(-cap[:, 0], cap[:, 1])), 'capacity_negative': _per_axis(cap[:, 0]),
                 'capacity_positive': _per_axis(cap[:, 1])}
    hold = {'load': _per_axis(load), 'currents_A': dict(zip(b.names, i.tolist(), strict=True)),
            'max_current_A': float(np.abs(i).max()), 'saturated': bool(np.abs(i).max() > b.limit)}
    top = float(cap[0, 1]) if drag_max is None else float(drag_max)
    drags = np.linspace(0.0, top, points)
    sweep = {'drag_N': drags.tolist(),
             'max_current_A': [float(np.abs(holding_currents(b, [d, 0, 0, 0, 0, 0])).max()) for d in drags]}
    if b.resistance is not None:
        p = b.resistance * i * i
        hold.update(power_W=dict(zip(b.names, p.tolist(), strict=True)), total_power_W=float(p.sum()))
        sweep['total_power_W'] = [float(np.sum(b.resistance * holding_currents(b, [d, 0, 0, 0, 0, 0]) ** 2))
                                  for d in drags]
        i1 = holding_currents(b, [1.0, 0, 0, 0, 0, 0])
        i0 = holding_currents(b, np.zeros(6))
        out['power_at_1N_drag_W'] = float(np.sum(b.resistance * i1 * i1))
        out['power_at_rest_W'] = float(np.sum(b.resistance * i0 * i0))
    out['holding'] = hold
    out['drag_sweep'] = sweep
    return out


def electrical_series(currents: np.ndarray, dt: float, resistance: np.ndarray,
                      inductance: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per period k and coil, with the voltage v_k held and the RL response i(t) = A + (i_{k-1} - A) e^{-t R/L},
    A = v/R, between the period currents: (voltage (K, n) V, supply power averaged over the period (K, n) W,
    heat (K, n) J = integral of R i(t)^2).  Energy drawn minus heat is the change of (1/2) L i^2 (tests)."""
    i = np.asarray(currents, float)
    prev = np.vstack([np.zeros((1, i.shape[1])), i[:-1]])
    r, ell = np.asarray(resistance, float), np.asarray(inductance, float)
    v = coil_voltages(i, dt, r, ell)
    a = r / ell
    c = np.exp(-a * dt)
    amp = v / r
    rest = prev - amp
    mean = amp + rest * (1 - c) / (a * dt)
    heat = r * (amp * amp * dt + 2 * amp * rest * (1 - c) / a + rest * rest * (1 - c * c) / (2 * a))
    return v, v * mean, heat


def run_cost(b: Built, traj: Trajectory) -> dict:
    """RMS/peak current per coil, and with R and L: peak voltage, supply power, energy, heat per coil."""
    i = traj.currents
    dt = traj.dt
    out = {'duration_s': float(len(traj.t) * dt),
           'rms_current_A': dict(zip(b.names, np.sqrt(np.mean(i * i, axis=0)).tolist(), strict=True)),
           'peak_current_A': dict(zip(b.names, np.abs(i).max(axis=0).tolist(), strict=True)),
           'saturated_periods': int(np.sum(traj.saturated))}
    if b.resistance is not None and b.inductance is not None and np.all(b.resistance > 0):
        v, pc, hc = electrical_series(i, dt, b.resistance, b.inductance)
        p = np.sum(pc, axis=1)
        heat = np.sum(hc, axis=0)
        out.update(peak_voltage_V=float(np.abs(v).max()),
                   peak_voltage_per_coil_V=dict(zip(b.names, np.abs(v).max(axis=0).tolist(), strict=True)),
                   peak_supply_power_W=float(p.max()), mean_supply_power_W=float(p.mean()),
                   energy_J=float(np.sum(p) * dt), drawn_energy_J=float(np.sum(np.maximum(p, 0.0)) * dt),
                   heat_J=dict(zip(b.names, heat.tolist(), strict=True)), total_heat_J=float(heat.sum()),
                   supply_power_W=p)  # the series for the figure; dropped from JSON
    return out


def _run(b: Built, name: str) -> tuple[Trajectory, object]:
    sched = ex.step_schedule(b.config, b.spec.equilibrium) if name == 'step' else ex.drag_schedule(b.config)
    traj = b.sim.run(sched)
    if traj.events:
        e = traj.events[0]
        raise DesignFailed(f'touchdown on the {e.surface} at t = {e.t:.3f} s in the {name} experiment')
    if not np.all(np.isfinite(traj.pose)):
        raise DesignFailed(f'the {name} experiment diverged')
    return traj, sched


def dynamic(b: Built, experiments: tuple[str, ...] = ('step', 'drag')) -> dict:
    """The closed-loop experiments' cost (and the step RMSE, m and rad)."""
    out: dict = {'dynamic': {}}
    for name in experiments:
        traj, sched = _run(b, name)
        out['dynamic'][name] = run_cost(b, traj)
        if name == 'step':
            out['step_rmse'] = ex.step_rmse(traj, sched.windows['step'])
            out['_step_t'] = traj.t
    return out


def stability(b: Built) -> dict:
    """Open-loop poles (rad/s), the unstable ones, and the PD design per axis."""
    a, _ = b.rig.state_space(b.spec.table)
    poles = np.linalg.eigvals(a)
    unstable = sorted(float(p.real) for p in poles if p.real > 1e-6 * max(1.0, np.abs(poles).max()))
    d = b.sim.design
    pd = {}
    for j, m in enumerate(d.margins):
        pd[m.axis] = {'kp': float(d.kp[j]), 'kd': float(d.kd[j]), 'crossover_hz': float(m.crossover_hz),
                      'phase_margin_deg': float(m.phase_margin_deg),
                      'gain_margin_upper_db': float(m.gain_margin_upper_db),
                      'gain_margin_lower_db': float(m.gain_margin_lower_db), 'delay_margin_s': float(m.delay_margin_s)}
    k = b.spec.table.stiffness
    return {'stability': {'open_loop_poles_real': sorted(float(p.real) for p in poles),
                          'unstable_poles': unstable, 'n_unstable': len(unstable),
                          'earnshaw_trace_N_per_m': float(np.trace(k[:3, :3])),
                          'stiffness_diagonal': dict(zip(POSE, np.diag(k).tolist(), strict=True)),
                          'bandwidth_hz': float(d.bandwidth_hz), 'damping': float(d.damping), 'pd': pd}}


def header(b: Built) -> dict:
    coils = b.rig.spec.coils
    out = {'rig': b.rig.spec.path, 'config': b.config.source, 'model': b.spec.name, 'n_coils': b.rig.n_coils,
           'coils': list(b.names), 'current_limit_A': b.limit,
           'operating_point': dict(zip(POSE, b.spec.equilibrium.tolist(), strict=True)),
           'bias_currents_A': dict(zip(b.names, (b.spec.bias if b.spec.bias is not None
                                                 else np.zeros(len(coils))).tolist(), strict=True)),
           'derivatives': {row: dict(zip(('fx', 'fy', 'fz', 'mx', 'my', 'mz'), vals.tolist(), strict=True))
                           for row, vals in zip(('x', 'y', 'z', 'rot_x', 'rot_y', 'rot_z', *b.names), b.spec.table.si,
                                                strict=True)},
           'electrical': {c.name: {'resistance_ohm': c.resistance, 'inductance_H': c.inductance,
                                   'supply_voltage_V': c.supply_voltage, 'source': c.electrical} for c in coils}}
    return out


SECTIONS = ('authority', 'holding', 'dynamic', 'stability')


def evaluate(design: Design, sections: tuple[str, ...] = SECTIONS, load: np.ndarray | None = None,
             with_map: bool = True, experiments: tuple[str, ...] = ('step', 'drag')) -> dict:
    """The report of one design (the sections asked for); raises MsbsError subclasses for a failed design."""
    with tempfile.TemporaryDirectory(prefix='msbs-design-') as folder:
        b = Built(design, folder)
        out = header(b)
        if 'authority' in sections:
            out.update(authority(b, with_map))
        if 'holding' in sections:
            out.update(holding(b, load))
        if 'stability' in sections:
            out.update(stability(b))
        if 'dynamic' in sections:
            out.update(dynamic(b, experiments))
    return out


def to_json(report: dict) -> dict:
    """The report without its plotting series, NaN and inf as null."""
    def clean(v):
        if isinstance(v, dict):
            return {k: clean(x) for k, x in v.items() if not str(k).startswith('_') and k != 'supply_power_W'}
        if isinstance(v, (list, tuple)):
            return [clean(x) for x in v]
        if isinstance(v, np.ndarray):
            return clean(v.tolist())
        if isinstance(v, float) and not math.isfinite(v):
            return None
        return v
    return clean(report)
