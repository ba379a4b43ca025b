"""`msbs design`: a rig's authority, holding cost, dynamic cost and stability; `msbs design sweep`: the same over
a list of designs (full factorial or Latin hypercube, Monte Carlo tolerances) on a process pool or a Dask cluster.

    msbs design [--config RIG] [--run-config FILE] [--model linear|coil] [--load FX FY FZ MX MY MZ] [--json]
                [--plot DIR]
    msbs design sweep [--config RIG] --vary KEY=START:STOP:N ... --metric NAME ... [--lhs N] [--workers N]
                [--scheduler tcp://HOST:PORT] [-o FILE.csv] [--plot DIR]
    msbs design sweep --tolerance KEY=SIGMA ... [--samples N] --metric NAME ...

Keys: ``rig.<path>`` of the rig file (``rig.electromagnets.coils[0:4].radial_offset``, ``rig.electromagnets.turns``,
``rig.permanent_magnets[*].z_offset``, ...) or a run-configuration key (``control.bandwidth_hz``); metrics: the
dotted names of ``msbs design --json`` and ``step_rmse``.  Every key and JSON name: ``src/msbs_core/docs/design.md``.
"""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

from msbs_core import units
from msbs_core.cli import Subcommands
from msbs_core.cli import args as args_
from msbs_core.control.allocation import WRENCH_NAMES
from msbs_core.errors import InputError
from msbs_core.kernel.compiled import ENGINES

MAX_DESIGNS = 1_000_000
MAX_LOAD = 1e4  #: N or N m, a steady load on the model


def register(sub: Subcommands) -> None:
    p = sub.add_parser('design', help="a rig's authority, holding and dynamic cost, stability; sweeps",
                       description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument('action', nargs='?', choices=('report', 'sweep'), default='report',
                   help='report (default): one rig; sweep: a list of designs')
    p.add_argument('--config', metavar='RIG', help='rig file (default: the shipped paper rig)')
    p.add_argument('--run-config', metavar='FILE', help='run configuration merged over config/sim.yaml')
    p.add_argument('--model', choices=('linear', 'coil'), default='linear',
                   help="force model of the experiments (default linear: the rig's own derivative table)")
    p.add_argument('--load', nargs=6, type=args_.number(-MAX_LOAD, MAX_LOAD), metavar=('FX', 'FY', 'FZ', 'MX', 'MY',
                                                                                         'MZ'),
                   help='steady load for the holding cost, N and N m (default 1 N of drag along +x)')
    p.add_argument('--seed', type=args_.seed, default=0, help='run seed (and the Latin hypercube / Monte Carlo seed)')
    p.add_argument('--json', action='store_true', help='print the report (or the sweep rows) as JSON')
    p.add_argument('--plot', metavar='DIR', help='write the PNG figures into this folder')
    p.add_argument('--vary', action='append', default=[], metavar='KEY=START:STOP:N', help='sweep: a varied key')
    p.add_argument('--metric', action='append', default=[], metavar='NAME', help='sweep: a metric (repeatable)')
    p.add_argument('--lhs', type=args_.integer(1, MAX_DESIGNS), metavar='N',
                   help='sweep: N designs on a Latin hypercube instead of the full factorial')
    p.add_argument('--tolerance', action='append', default=[], metavar='KEY=SIGMA',
                   help='sweep: Monte Carlo 1-sigma tolerance (SI) of a key, one draw per selected item')
    p.add_argument('--samples', type=args_.integer(1, MAX_DESIGNS), default=20, metavar='N',
                   help='sweep: Monte Carlo samples (default 20)')
    p.add_argument('--workers', type=args_.integer(0, 1024), metavar='N',
                   help='sweep: process-pool size (default: the CPUs; 0 = serial in this process)')
    p.add_argument('--scheduler', metavar='tcp://HOST:PORT', help='sweep: run on this Dask cluster')
    p.add_argument('-o', '--output', metavar='FILE.csv', help='sweep: write the table here')
    p.add_argument('--engine', choices=ENGINES, default='kernel',
                   help='closed-loop runs: kernel (compiled, default) or python (the reference)')
    p.set_defaults(func=run)


def _base(args: argparse.Namespace):
    from msbs_core.design.report import Design  # the evaluation (scipy's LP, the coil model): when it runs

    return Design(rig_file=args.config, config_file=args.run_config, model=args.model, seed=args.seed,
                  engine=args.engine)


def run(args: argparse.Namespace) -> int:
    plot = Path(args.plot) if args.plot else None
    if plot is not None and plot.exists() and not plot.is_dir():
        raise InputError(f'--plot {plot}: is a file; expected a folder')
    if args.action == 'sweep':
        return _sweep(args, plot)
    for opt in ('vary', 'metric', 'tolerance'):
        if getattr(args, opt):
            raise InputError(f'--{opt}: only with msbs design sweep')
    from msbs_core.design.report import evaluate, to_json

    report = evaluate(_base(args), load=None if args.load is None else np.array(args.load))
    if plot is not None:
        from msbs_core.design.plots import report_figures
        report['figures'] = [str(p) for p in report_figures(report, plot)]
    out = to_json(report)
    if args.json:
        json.dump(out, sys.stdout, indent=1)
        print()
    else:
        print('\n'.join(_text(out)))
    return 0


def _axes(d: dict, fmt: str = '{:9.4g}') -> str:
    return ' '.join(fmt.format(d[k]) for k in WRENCH_NAMES)


def _text(r: dict) -> list[str]:
    hold = r['holding']
    lines = [f'rig {r["rig"]}: {r["n_coils"]} coils, current limit {r["current_limit_A"]:g} A, model {r["model"]}',
             'operating point: ' + ', '.join(f'{k} {v * s:+.3f} {u}' for (k, v), s, u in
                                              zip(r['operating_point'].items(), units.POSE_DISPLAY_SCALE,
                                                  units.POSE_DISPLAY_UNITS, strict=True))]
    e = next(iter(r['electrical'].values()))
    lines.append(f'coil electrical data (first coil): R {e["resistance_ohm"]} ohm, L {e["inductance_H"]} H, supply '
                 f'{e["supply_voltage_V"] or "unlimited"} V ({e["source"] or "not stated"})')
    lines += ['', f'{"":28}' + ' '.join(f'{k:>9}' for k in WRENCH_NAMES) + '   (N, N m)',
              f'{"authority (LP, at the limit)":28}' + _axes(r['authority']),
              f'{"authority, worst over range":28}' + _axes(r['authority_map_min']),
              f'{"capacity (first coil full)":28}' + _axes(r['capacity']),
              f'singular values of B (moments / 0.1 m): {", ".join(f"{v:.4g}" for v in r["singular_values"])}; '
              f'condition number {r["condition_number"]:.3g}', '']
    load = ' '.join(f'{v:g}' for v in hold['load'].values())
    lines.append(f'holding the load ({load}): largest current {hold["max_current_A"]:.3f} A'
                 + (f', I^2 R {hold["total_power_W"]:.2f} W' if 'total_power_W' in hold else ''))
    if 'power_W' in hold:
        lines.append('  per coil W: ' + ', '.join(f'{k} {v:.2f}' for k, v in hold['power_W'].items()))
    if 'power_at_1N_drag_W' in r:
        lines.append(f'holding 1 N of drag: {r["power_at_1N_drag_W"]:.2f} W; at rest {r["power_at_rest_W"]:.2f} W')
    for name, d in r['dynamic'].items():
        lines.append(f'{name} experiment ({d["duration_s"]:g} s): peak current '
                     f'{max(d["peak_current_A"].values()):.2f} A, RMS {max(d["rms_current_A"].values()):.2f} A '
                     f'(worst coil), {d["saturated_periods"]} saturated periods')
        if 'peak_voltage_V' in d:
            lines.append(f'  peak voltage {d["peak_voltage_V"]:.1f} V, supply power peak '
                         f'{d["peak_supply_power_W"]:.1f} W mean {d["mean_supply_power_W"]:.2f} W, energy '
                         f'{d["energy_J"]:.1f} J, heat {d["total_heat_J"]:.1f} J (worst coil '
                         f'{max(d["heat_J"].values()):.1f} J)')
    rm = r['step_rmse']
    lines.append('step RMSE: ' + ', '.join(f'{k} {v * s:.4f} {u}' for (k, v), s, u in
                                           zip(rm.items(), units.POSE_DISPLAY_SCALE, units.POSE_DISPLAY_UNITS,
                                               strict=True)))
    st = r['stability']
    lines += ['', f'open-loop unstable poles (Earnshaw): {", ".join(f"{p:.3f}" for p in st["unstable_poles"])} 1/s '
              f'(trace of the force stiffness {st["earnshaw_trace_N_per_m"]:.2e} N/m)',
              f'PD design ({st["bandwidth_hz"]:g} Hz, damping {st["damping"]:g}):',
              f'{"axis":6} {"kp":>10} {"kd":>10} {"fc Hz":>7} {"PM deg":>7} {"GM+ dB":>7} {"DM ms":>6}']
    for axis, m in st['pd'].items():
        lines.append(f'{axis:6} {m["kp"]:10.4g} {m["kd"]:10.4g} {m["crossover_hz"]:7.2f} {m["phase_margin_deg"]:7.1f} '
                     f'{m["gain_margin_upper_db"]:7.1f} {m["delay_margin_s"] * 1e3:6.2f}')
    if r.get('figures'):
        lines.append('figures: ' + ', '.join(r['figures']))
    return lines


def _sweep(args: argparse.Namespace, plot: Path | None) -> int:
    from msbs_core.design import sweep as sw

    if not args.metric:
        raise InputError('msbs design sweep: give at least one --metric NAME (e.g. authority, step_rmse)')
    if not args.vary and not args.tolerance:
        raise InputError('msbs design sweep: give --vary KEY=START:STOP:N or --tolerance KEY=SIGMA')
    if args.vary and args.tolerance:
        raise InputError('msbs design sweep: --vary and --tolerance are separate studies; give one kind')
    if args.output:
        args.output = str(args_.output_file(args.output, '-o', ('.csv',), '.csv'))
    metrics = tuple(args.metric)
    sw.sections_for(metrics)  # unknown metric names fail before any design runs
    base = _base(args)
    if args.tolerance:
        tol = [sw.parse_tolerance(t) for t in args.tolerance]
        tasks = sw.tolerance_tasks(base, tol, args.samples, args.seed, metrics, {})
        varied = sorted({k for t in tasks for k in (*t.add, *t.values)})
    else:
        varies = [sw.parse_vary(v) for v in args.vary]
        points = sw.latin_hypercube(varies, args.lhs, args.seed) if args.lhs else sw.factorial(varies)
        if len(points) > MAX_DESIGNS:
            raise InputError(f'--vary: {len(points)} designs; expected at most {MAX_DESIGNS}')
        tasks = [sw.Task(n, base, p, {}, metrics) for n, p in enumerate(points)]
        varied = [v.key for v in varies]
    rows = sw.run_sweep(tasks, workers=args.workers, scheduler=args.scheduler,
                        progress=sw.progress_bar(len(tasks)))
    header, body = sw.table(rows, varied)
    if args.output:
        sw.write_csv(args.output, header, body)
    if plot is not None:
        from msbs_core.design.plots import sweep_figures
        sweep_figures(header, body, varied, list(metrics), plot)
    if args.json:
        extra = {'spread': sw.spread(header, body, varied)} if args.tolerance else {}
        json.dump({'header': header, 'rows': body, **extra}, sys.stdout, indent=1, default=float)
        print()
    else:
        if args.tolerance:
            for col, s in sw.spread(header, body, varied).items():
                print(f'{col:40} mean {s["mean"]:.6g}  std {s["std"]:.3g}  min {s["min"]:.6g}  max {s["max"]:.6g}')
        else:
            print(','.join(header))
            for r in body:
                print(','.join('' if v is None else (f'{v:.6g}' if isinstance(v, float) else str(v)) for v in r))
        failed = sum(1 for r in body if r[-2] != 'ok')
        print(f'{len(body)} designs, {failed} failed' + (f'; table written to {args.output}' if args.output else ''),
              file=sys.stderr)
    return 0
