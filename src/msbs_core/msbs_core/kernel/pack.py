"""The reference components of a run packed into the compiled loop's arrays, and its records back into a
:class:`~msbs_core.sim.simulation.Trajectory`.

Everything the kernel needs is read from the built components (the same builders as the reference), through
their public members: the plant's mass, inertia, test section and linear force model, the sensor's noise stream
(drawn here in the reference's blocks), the PD law's gains, setpoint queue and feed-forward (computed by the law
itself), the allocator's pseudo-inverse and bias, the amplifier's lag, delay and voltage reach.  The kernel
expresses the linear force model and the coil model of a :class:`~msbs_core.rig.model.Rig` (its tables,
``Rig.kernel_tables``) with the six PD loops or the LQG law; anything else (another force model or plugin) is for
the reference (:func:`unsupported` says why).
"""
from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from msbs_core.components.force_models import CoilForceModel
from msbs_core.components.plant import SURFACES, Event, check_finite
from msbs_core.components.sensor import NOISE_BLOCK, noise_block
from msbs_core.control.lqr import LQGController
from msbs_core.control.pd import PDController
from msbs_core.errors import InputError
from msbs_core.kernel import compiled
from msbs_core.kernel.plant_step import coil_arrays, compiles_coil_model, linear_arrays, plant_arrays
from msbs_core.physics.loop_field import J_COEFFS

#: events kept per run (a run that does not stop at its first touchdown may touch many times)
EVENT_CAPACITY = 4096
#: the kernel's per-run inputs, in the order of ``loop.closed_loop``'s arguments (before dt and stop)
INPUTS = ('x0', 'plant_p', 'inertia', 'inv_inertia', 'bounds', 'clear_box', 'w0', 'gain', 'stiff', 'lin_p',
          'noise', 'sens_p', 'kp', 'kd', 'inertia6', 'ctl_eq', 'pinv', 'bias', 'ctl_p', 'sp_t', 'sp_r', 'sp_ff',
          'r0', 'ff0', 'ext_t', 'ext_w', 'amp_p', 'vc', 'vreach', 'lq_A', 'lq_B', 'lq_C', 'lq_Kf', 'lq_F', 'lq_Sr',
          'lq_Sw', 'lq_dist', 'sp_dr', 'dr0', 'co_p', 'co_node', 'co_src', 'j_coeffs')


def unsupported(sim) -> str | None:
    """Why the kernel cannot run ``sim`` (a :class:`~msbs_core.sim.simulation.Simulation`), or None if it can."""
    law, fm = sim.controller, sim.plant.force_model
    if not isinstance(law, (PDController, LQGController)):
        return f'the control law {type(law).__name__} is not compiled'
    if sim.plant.inline_force:
        return None
    if not isinstance(fm, CoilForceModel) or not compiles_coil_model(fm):
        return f'the {sim.spec.name} force model ({type(fm).__name__}) is not compiled'
    if isinstance(law, PDController) and not np.array_equal(law.K, fm.stiffness):
        return "the law's stiffness is not the rig's (the compiled loop takes one K for the stages and Eq. 13)"
    return None


def _force_arrays(fm, law, nc: int) -> dict:
    """The force model's inputs: the linear model's (``plant_step.linear_arrays``) with the coil model's off,
    or the coil model's tables (``loop.coil_wrench``) with the linear ones zero."""
    if not isinstance(fm, CoilForceModel):
        return {**linear_arrays(fm), 'co_p': np.zeros(4), 'co_node': np.zeros((1, 28)), 'co_src': np.zeros((1, 8)),
                'j_coeffs': np.array(J_COEFFS, dtype=float)}
    return {'w0': np.zeros(6), 'gain': np.zeros((6, nc)), 'lin_p': np.zeros(8),
            **coil_arrays(fm)}


def _lqg_arrays(law) -> dict:
    """The LQG law's matrices for the kernel (``loop.closed_loop``'s ``lq_*``); 1 x 1 placeholders for the PD law."""
    if not isinstance(law, LQGController):
        return {'lq_A': np.zeros((1, 1)), 'lq_B': np.zeros((1, 6)), 'lq_C': np.zeros((6, 1)),
                'lq_Kf': np.zeros((1, 6)), 'lq_F': np.zeros((6, 1)), 'lq_Sr': np.zeros((1, 6)),
                'lq_Sw': np.zeros((1, 6)), 'lq_dist': np.zeros(6, dtype=np.int64)}
    d = law.design
    sr, sw = law.stationary_selectors
    n = d.A.shape[0]

    def c(a):
        return np.ascontiguousarray(a, dtype=float)
    return {'lq_A': c(d.A), 'lq_B': c(d.B), 'lq_C': c(d.C), 'lq_Kf': c(d.Kf), 'lq_F': c(d.F), 'lq_Sr': c(sr),
            'lq_Sw': c(sw), 'lq_dist': np.arange(n, dtype=np.int64)[d.blocks['disturbance']]}


def _queue(items, check) -> tuple[np.ndarray, list]:
    """Time-stamped commands in the order a CommandQueue applies them: by effective time, ties in arrival order."""
    for t, _ in items:
        if not math.isfinite(t):
            raise InputError(f'{check} effective_time: expected a finite time, got {t}')
    ordered = sorted(((float(t), n, v) for n, (t, v) in enumerate(items)), key=lambda item: item[:2])
    return np.array([t for t, _, _ in ordered], dtype=float), [v for _, _, v in ordered]


def pack_noise(sim, schedule, seed: int | None = None) -> np.ndarray:
    """(>= K, 6) the sensor's noise stream of run ``seed`` (default: ``sim``'s sensor as reset), m and rad, drawn in
    the reference's blocks of NOISE_BLOCK samples (at most one sample per period)."""
    from msbs_core.sim.builders import component_seeds

    sensor = sim.sensor
    n_periods = math.floor(schedule.duration / sim.dt + 1e-9)
    rng = sensor.rng if seed is None else np.random.default_rng(component_seeds(int(seed))['sensor'])
    blocks = max(1, -(-n_periods // NOISE_BLOCK))
    return np.concatenate([noise_block(rng, sensor.noise_std) for _ in range(blocks)])


def pack(sim, schedule, initial_pose: np.ndarray | None = None, seed: int | None = None) -> dict:
    """The kernel's inputs for one run of ``sim`` over ``schedule`` (``Simulation.run``'s arguments); ``seed``
    (default the simulation's) selects the sensor's noise stream.  Resets ``sim``'s components."""
    from msbs_core.control.law import encode_pose

    sim.reset()
    plant, sensor, law, amp = sim.plant, sim.sensor, sim.controller, sim.amplifier
    alloc, fm = law.allocator, plant.force_model
    if initial_pose is not None:
        plant.reset(initial_pose)
    x0 = np.array(plant.state_tuple())
    plant.reset()
    n_periods = math.floor(schedule.duration / sim.dt + 1e-9)
    noise = pack_noise(sim, schedule, seed)
    # setpoints as the law queues them (checked, clamped) with the feed-forward the law computes for each
    sp_t, sp_vals = _queue([(t, law.clamp_setpoint(encode_pose(p) if len(p) == 6 else p))
                            for t, p in schedule.setpoints], 'setpoint')
    sp_r = np.array([[float(v) for v in r] for r in sp_vals], dtype=float).reshape(-1, 6)
    sp_ff, sp_dr = np.empty_like(sp_r), np.zeros_like(sp_r)
    lqg = isinstance(law, LQGController)
    for n, r in enumerate(sp_r):  # the law's own reaction to each setpoint (its feed-forward, its offset)
        law.on_setpoint(tuple(float(v) for v in r))
        sp_ff[n] = law.feedforward_wrench
        if lqg:
            sp_dr[n] = law.setpoint_offset
    law.reset()
    ext_t, ext_vals = _queue([(t, check_finite(w, 'external wrench', (6,))) for t, w in schedule.wrenches],
                             'external wrench')
    bounds = plant.bounds
    arrays = plant_arrays(plant.mass, plant.weight, plant.inertia, plant.substeps, bounds, plant.body_length,
                          plant.body_radius, sim.dt)
    nc = amp.n_coils
    return {
        'x0': x0,
        **arrays, **_force_arrays(fm, law, amp.n_coils),
        'bounds': np.zeros((3, 2)) if bounds is None else np.ascontiguousarray(bounds, dtype=float),
        'clear_box': np.array(plant.clear_box if bounds is not None else (0.0,) * 6, dtype=float),
        'noise': noise,
        'sens_p': np.array([sensor.rate, sensor.delay_samples, *sensor.resolution], dtype=float),
        'kp': np.array(law.kp if not lqg else (0.0,) * 6, dtype=float),
        'kd': np.array(law.kd if not lqg else (0.0,) * 6, dtype=float),
        'inertia6': np.array(law.inertia6 if not lqg else (0.0,) * 6, dtype=float),
        'ctl_eq': np.array(law.equilibrium, dtype=float),
        'pinv': np.ascontiguousarray(alloc.pinv, dtype=float),
        'bias': np.zeros(nc) if alloc.bias is None else np.array(alloc.bias, dtype=float),
        'ctl_p': np.array([0.0 if lqg else law.design.tau_d, alloc.limit, alloc.bias is not None, lqg], dtype=float),
        'sp_t': sp_t, 'sp_r': sp_r, 'sp_ff': sp_ff,
        'r0': np.array(law.setpoint, dtype=float), 'ff0': np.array(law.feedforward_wrench, dtype=float),
        'ext_t': ext_t, 'ext_w': np.array([list(w) for w in ext_vals], dtype=float).reshape(-1, 6),
        'amp_p': np.array([amp.a, amp.limit, amp.delay_periods, amp.voltage_limit is not None], dtype=float),
        'vc': np.array(amp.voltage_decay or (0.0,) * nc, dtype=float),
        'vreach': np.array(amp.voltage_reach or (0.0,) * nc, dtype=float),
        **_lqg_arrays(law), 'sp_dr': sp_dr,
        'dr0': np.array(law.setpoint_offset if lqg else (0.0,) * 6, dtype=float),
        'n_periods': n_periods, 'dt': sim.dt, 'stop': bool(sim.stop_on_touchdown),
    }


def _outputs(lead: tuple[int, ...], n_periods: int, nc: int) -> dict:
    """Record arrays (``lead`` + (K, ...)) for the kernel to fill."""
    six = lead + (n_periods, 6)
    return {'P': np.empty(six), 'Y': np.empty(six), 'R': np.empty(six), 'W': np.empty(six), 'E': np.empty(six),
            'U': np.empty(lead + (n_periods, nc)), 'I': np.empty(lead + (n_periods, nc)), 'X': np.empty(six),
            'S': np.zeros(lead + (n_periods,), dtype=np.bool_), 'ev_k': np.zeros(lead + (EVENT_CAPACITY,), np.int64),
            'ev_s': np.zeros(lead + (EVENT_CAPACITY,), np.int64), 'ev_p': np.zeros(lead + (EVENT_CAPACITY, 3))}


def _events(ev_k, ev_s, ev_p, count: int, dt: float) -> list[Event]:
    return [Event(0.0 + int(ev_k[n]) * dt, SURFACES[int(ev_s[n]) // 2][int(ev_s[n]) % 2],
                  tuple(float(v) for v in ev_p[n])) for n in range(count)]


def _trajectory(out: dict, used: int, n_events: int, dt: float):
    from msbs_core.sim.simulation import Trajectory

    sl = slice(0, used)
    return Trajectory(np.arange(used) * dt, out['P'][sl], out['Y'][sl], out['R'][sl], out['W'][sl], out['E'][sl],
                      out['U'][sl], out['I'][sl], out['X'][sl], out['S'][sl],
                      _events(out['ev_k'], out['ev_s'], out['ev_p'], n_events, dt), dt)


def run(sim, schedule, initial_pose: np.ndarray | None = None):
    """``sim.run(schedule, initial_pose=...)`` in the compiled loop: the same :class:`Trajectory`."""
    loop = compiled.loop_module()
    p = pack(sim, schedule, initial_pose)
    out = _outputs((), p['n_periods'], len(p['bias']))
    compiled.announce('closed_loop')
    used, n_events = loop.closed_loop(*(p[k] for k in INPUTS), p['dt'], p['stop'], *out.values())
    return _trajectory(out, int(used), int(n_events), p['dt'])


def _stack(packs: Sequence[dict], name: str) -> np.ndarray:
    """One input of every run with a leading run axis; the queues padded with commands that are never due, the
    coil model's tables (designs with other node or source counts) with nodes of no weight at the body's origin
    and sources of no strength far away (each adds exactly zero)."""
    arrays = [p[name] for p in packs]
    pads = {'co_node': np.zeros(28), 'co_src': np.array([1e3, 0.0, 0.0, 0.0, 0.0, 1.0, 1e-3, 0.0])}
    if name in ('sp_t', 'ext_t', 'sp_r', 'sp_ff', 'sp_dr', 'ext_w', 'noise', *pads):
        rows = max(a.shape[0] for a in arrays)
        fill = pads.get(name, math.inf if name.endswith('_t') else 0.0)
        arrays = [a if a.shape[0] == rows else
                  np.concatenate([a, np.broadcast_to(fill, (rows - a.shape[0],) + a.shape[1:])]) for a in arrays]
    return np.ascontiguousarray(np.stack(arrays))


def run_batch_arrays(packs: Sequence[dict]) -> tuple[dict, np.ndarray, np.ndarray]:
    """Many runs in one call of the compiled loop, spread over the CPUs (``loop.closed_loop_batch``): the record
    arrays with a leading run axis (P, Y, R, W, E, X (N, K, 6), U, I (N, K, n_coils), S (N, K), events), the
    periods each run used (N,) and its event count (N,).  All runs need the same control period and coil count."""
    loop = compiled.loop_module()
    first = packs[0]
    dt, stop, n_periods = first['dt'], first['stop'], max(p['n_periods'] for p in packs)
    if any(p['dt'] != dt or p['stop'] != stop or len(p['bias']) != len(first['bias']) for p in packs):
        raise InputError('kernel batch: every run needs the same control period, touchdown rule and coil count')
    n = len(packs)
    out = _outputs((n,), n_periods, len(first['bias']))
    used, n_events = np.zeros(n, np.int64), np.zeros(n, np.int64)
    compiled.announce('closed_loop_batch')
    loop.closed_loop_batch(*(_stack(packs, k) for k in INPUTS), dt, stop, *out.values(), used, n_events)
    np.minimum(used, [p['n_periods'] for p in packs], out=used)
    return out, used, n_events


def events_of(out: dict, n_events: np.ndarray, m: int, dt: float) -> list[Event]:
    """The touchdowns of run m of :func:`run_batch_arrays`."""
    return _events(out['ev_k'][m], out['ev_s'][m], out['ev_p'][m], int(n_events[m]), dt)


def run_batch(packs: Sequence[dict]) -> list:
    """:func:`run_batch_arrays` as one :class:`Trajectory` per packed run (:func:`pack`; views of the arrays)."""
    out, used, n_events = run_batch_arrays(packs)
    dt = packs[0]['dt']
    return [_trajectory({k: v[m] for k, v in out.items()}, int(used[m]), int(n_events[m]), dt)
            for m in range(len(packs))]
