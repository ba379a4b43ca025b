"""`msbs sim step|drag|calibrate`: the paper's experiments in one process (msbs_core.sim), tables and plots.

    msbs sim step [--config FILE] [--model linear|coil] [--seed N] [--duration S] [--json] [--plot FILE]

--duration stretches or shrinks the experiment: step -> hold = (S - settle) / 12; drag and calibrate -> the
averaging window per level/load.  With no --config the shipped config/sim.yaml (paper rig) is used.
"""
from __future__ import annotations

import argparse
import json
import math
import sys
import time

import numpy as np

from msbs_core import units
from msbs_core.cli import Subcommands
from msbs_core.cli import args as args_
from msbs_core.errors import ConfigError, InputError, MsbsError
from msbs_core.kernel.compiled import ENGINES
from msbs_core.rig.paper import STEP_RMSE
from msbs_core.sim import experiments as ex
from msbs_core.sim.run_config import MAX_DURATION, load_run_config
from msbs_core.sim.simulation import Simulation, Trajectory, stderr_progress


def register(subparsers: Subcommands) -> None:
    parser = subparsers.add_parser('sim', help='closed-loop 6-DOF simulation: step response, drag, calibration',
                                   description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument('experiment', choices=('step', 'drag', 'calibrate'))
    parser.add_argument('--config', help='run configuration YAML merged over config/sim.yaml')
    parser.add_argument('--rig', metavar='RIG', help="rig file (sets plant.rig_file, and plant.table: rig, the "
                        "rig's own derivative table)")
    parser.add_argument('--model', choices=('linear', 'coil'), help='force model (default: plant.model)')
    parser.add_argument('--seed', type=args_.seed, default=0, help=f'run seed in [0, {args_.SEED_MAX}] (default 0)')
    parser.add_argument('--duration', type=args_.duration, metavar='S',
                        help=f'experiment length in s, at most {MAX_DURATION:g} (see above)')
    parser.add_argument('--json', action='store_true', help='print the results as JSON on stdout')
    parser.add_argument('--plot', metavar='FILE', help='write a plot (step: Fig. 14 style, drag: Fig. 15 style); '
                        '.png (added when the name has no suffix), .pdf or .svg')
    parser.add_argument('--no-noise', action='store_true', help='zero sensor noise and quantisation')
    parser.add_argument('--engine', choices=ENGINES, default='kernel',
                        help='kernel: the compiled closed loop (default); python: the reference it equals')
    parser.set_defaults(func=run)


def _overrides(args: argparse.Namespace, config) -> dict:
    if args.duration is None:
        return {}
    d = args.duration
    if not (math.isfinite(d) and 0 < d <= MAX_DURATION):
        raise InputError(f'--duration: expected a number of seconds in (0, {MAX_DURATION:g}], got {d}')
    e = config['experiments']
    if args.experiment == 'step':
        hold = (d - e['step']['settle']) / 12.0
        if hold <= 0:
            raise InputError(f'--duration {d}: must exceed the step settle time {e["step"]["settle"]} s')
        return {'experiments': {'step': {'hold': hold}}}
    if args.experiment == 'drag':
        avg = d / len(e['drag']['levels']) - e['drag']['settle']
        if avg <= 0:
            raise InputError(f'--duration {d}: too short for {len(e["drag"]["levels"])} drag levels')
        return {'experiments': {'drag': {'average': avg}}}
    c = e['calibrate']
    avg = d / (c['fit_loads'] + c['test_loads']) - c['settle']
    if avg <= 0:
        raise InputError(f'--duration {d}: too short for {c["fit_loads"] + c["test_loads"]} loads')
    return {'experiments': {'calibrate': {'average': avg}}}


def _run(sim: Simulation, schedule, label: str) -> tuple[Trajectory, float]:
    progress = stderr_progress(label) if schedule.duration > 3.0 else None
    t0 = time.perf_counter()
    traj = sim.run(schedule, progress=progress)
    wall = time.perf_counter() - t0
    if progress is not None:
        print(f'\r{label}: {traj.t[-1] + sim.dt:.1f} s simulated in {wall:.1f} s '
              f'({(traj.t[-1] + sim.dt) / wall:.0f}x real time)', file=sys.stderr)
    return traj, wall


def _events(traj: Trajectory) -> list[dict]:
    out = [{'t': e.t, 'surface': e.surface, 'position': list(e.position)} for e in traj.events]
    for e in out:
        print(f'warning: touchdown on the {e["surface"]} at t = {e["t"]:.3f} s; the run was stopped',
              file=sys.stderr)
    return out


class ResultError(MsbsError):
    """A run whose result is not a number (NaN or infinite): never printed as a result."""


def _check_finite(result: dict) -> None:
    """Refuse a result holding NaN or inf anywhere (nested dicts and lists), naming the first such entry."""
    stack = [('', result)]
    while stack:
        key, value = stack.pop()
        if isinstance(value, dict):
            stack.extend((f'{key}.{k}' if key else str(k), v) for k, v in value.items())
        elif isinstance(value, (list, tuple, np.ndarray)):
            stack.extend((f'{key}[{i}]', v) for i, v in enumerate(value))
        elif isinstance(value, (float, np.floating)) and not math.isfinite(value):
            raise ResultError(f'the result {key} is {value}: not reporting it (a window without samples, or a '
                              'diverged run); check the experiment settings')


def _write_plot(plot, args: argparse.Namespace, *plot_args) -> None:
    try:
        args.plot = str(plot(*plot_args))
    except OSError as exc:
        raise InputError(f'--plot {args.plot}: cannot write ({exc.strerror or exc})') from None


def _load(args: argparse.Namespace):
    base = load_run_config(args.config)
    overrides = _overrides(args, base)
    if getattr(args, 'rig', None):
        overrides['plant'] = {'rig_file': args.rig, 'table': 'rig'}
    try:
        return load_run_config(args.config, overrides)
    except ConfigError as exc:
        if not overrides or not exc.key.startswith('experiments'):
            raise
        raise InputError(f'--duration {args.duration:g}: gives {exc.key} {exc.problem}; expected '
                         f'{exc.expected}') from None


def run(args: argparse.Namespace) -> int:
    if args.plot is not None:
        if args.experiment == 'calibrate':
            raise InputError('--plot: calibrate has no plot (step and drag have)')
        args.plot = str(args_.output_file(args.plot, '--plot', args_.PLOT_SUFFIXES, '.png'))
    config = _load(args)
    sim = Simulation(config, seed=args.seed, model=args.model, noise=not args.no_noise, engine=args.engine)
    spec = sim.spec
    result: dict = {'experiment': args.experiment, 'model': spec.name, 'seed': args.seed,
                    'engine': 'kernel' if sim.kernel_reason() is None else 'python',
                    'config': config.source,
                    'margins': [m.__dict__ for m in sim.design.margins]}
    K, B, M6, eq = spec.table.stiffness, spec.table.current_gain, sim.design.inertia6, spec.equilibrium
    if args.experiment == 'step':
        sched = ex.step_schedule(config, eq)
        traj, wall = _run(sim, sched, 'sim step')
        rmse = ex.step_rmse(traj, sched.windows['step'])
        result.update(rmse=rmse, paper_rmse=dict(STEP_RMSE),
                      ratio={k: rmse[k] / STEP_RMSE[k] for k in rmse},
                      rmse_measured=ex.step_rmse(traj, sched.windows['step'], measured=True))
        text = ['Step response RMSE (true pose - demand over each DOF\'s 2-hold window; Fig. 14):',
                f'{"DOF":6s} {"simulated":>11s} {"paper":>9s} {"ratio":>6s}']
        for j, k in enumerate(units.POSE_NAMES):
            s, unit = units.POSE_DISPLAY_SCALE[j], units.POSE_DISPLAY_UNITS[j]
            text.append(f'{k:6s} {rmse[k] * s:8.4f} {unit:3s}{STEP_RMSE[k] * s:8.4f} {rmse[k] / STEP_RMSE[k]:6.2f}')
        if args.plot:
            from msbs_core.sim.plots import plot_step
            _check_finite(rmse)
            _write_plot(plot_step, args, traj, args.plot, rmse, f'Step response, {spec.name} model, seed {args.seed}')
    elif args.experiment == 'drag':
        sched = ex.drag_schedule(config)
        traj, wall = _run(sim, sched, 'sim drag')
        rows = ex.drag_analysis(traj, sched.windows['drag'], K, B, M6, eq)
        result['drag'] = rows
        text = ['Drag sweep, Eq. 13 estimate of the static drag (mean over each window):',
                f'{"applied N":>10s} {"estimated N":>12s} {"error %":>8s}  mean commands Fx..Mz (body, N / N m)']
        for r in rows:
            c = ' '.join(f'{v:9.2e}' for v in r['commands'])
            text.append(f'{r["applied"]:10.4f} {r["estimated"]:12.6f} {r["error_pct"]:8.4f}  {c}')
        if args.plot:
            from msbs_core.sim.plots import plot_drag
            _check_finite({'drag': rows})
            _write_plot(plot_drag, args, rows, args.plot, f'Control commands vs drag, {spec.name} model, '
                        f'seed {args.seed}')
    else:
        sched = ex.calibration_schedule(config, sim.experiment_rng)
        traj, wall = _run(sim, sched, 'sim calibrate')
        fs = np.array(config.vector('experiments.calibrate.full_scale'))
        cal = ex.calibration_analysis(traj, sched.windows['loads'], fs)
        gsched = ex.gravity_calibration_schedule(config, eq)
        gtraj, gwall = _run(sim, gsched, 'sim calibrate (pitch)')
        grav = ex.gravity_calibration_analysis(gtraj, gsched.windows['pitch'], K, B, spec.mass * spec.gravity, eq)
        wall += gwall
        result.update(calibration=cal, gravity_calibration=grav)
        text = [f'Balance calibration: {cal["n_fit"]} loads fitted, {cal["n_test"]} other loads checked; '
                'error in % of full scale ' + str(fs.tolist()),
                f'{"":6s} ' + ' '.join(f'{k:>7s}' for k in ex.AXES_WRENCH),
                f'{"max":6s} ' + ' '.join(f'{v:7.3f}' for v in cal['max_abs_error_pct_fs'].values()),
                f'{"rms":6s} ' + ' '.join(f'{v:7.3f}' for v in cal['rms_error_pct_fs'].values()),
                (f'Gravity (pitch) calibration of the axial channel at {grav["pitch_deg"]} deg: '
                 f'scale {grav["scale"]:.5f}, offset {grav["offset_N"]:.2e} N, '
                 f'max residual {grav["max_residual_N"]:.2e} N')]
    _check_finite({k: v for k, v in result.items() if k not in ('margins',)})
    result['events'] = _events(traj)
    result['wall_time_s'] = wall
    if args.json:
        print(json.dumps(result, indent=2, default=float))
    else:
        print(sim.design.table())
        print('\n'.join(text))
        if args.plot:
            print(f'plot written to {args.plot}')
    return 1 if result['events'] else 0
