"""`msbs model` (equilibrium, derivative table vs the paper's Table 3, state space) and `msbs field`."""
from __future__ import annotations

import argparse
import json
import sys

import numpy as np

from msbs_core import units
from msbs_core.cli import Subcommands
from msbs_core.cli import args as args_
from msbs_core.control.allocation import missing_dofs
from msbs_core.errors import InputError
from msbs_core.paths import default_rig_file
from msbs_core.rig.paper import load_table3

ROWS, COLUMNS = units.PAPER_ROWS, units.PAPER_COLUMNS
#: Table 3 entries this project reads as misprints (row, column, printed, corrected, reason)
MISPRINTS = (('dI7', 'dFX', -146.255, -146.225, 'its three mirror entries (dI4-dI6 dFX) read 146.225'),)


#: largest coordinate of a field point, m (the rig file's positions are within +-10 m)
MAX_POINT = 100.0


def register(sub: Subcommands) -> None:
    p = sub.add_parser('model', help='equilibrium pose, derivative table (vs Table 3) and A/B of a rig',
                       description='Solve the zero-current weight equilibrium of a rig, compute its force/moment '
                                   'derivatives (Table 3 layout, paper units and frame) beside the published '
                                   'values, and the SI state-space matrices.')
    p.add_argument('--config', help=f'rig YAML file (default: the identified paper rig, {default_rig_file()})')
    p.add_argument('--json', action='store_true', help='machine-readable output')
    p.set_defaults(func=run_model)
    f = sub.add_parser('field', help='flux density B (T) of a rig at a point (m)')
    f.add_argument('--config', help='rig YAML file (default: the paper rig)')
    f.add_argument('--at', nargs=3, type=args_.number(-MAX_POINT, MAX_POINT, 'm'), metavar=('X', 'Y', 'Z'),
                   required=True, help=f'point in the REP 103 rig frame, m (each within +-{MAX_POINT:g})')
    f.add_argument('--current-of', nargs=2, action='append', default=[], metavar=('NAME', 'AMPS'),
                   help='current of a named coil in A (repeatable; others 0)')
    f.add_argument('--json', action='store_true', help='machine-readable output')
    f.set_defaults(func=run_field)


def _relative_error(computed: np.ndarray, published: np.ndarray) -> np.ndarray:
    with np.errstate(divide='ignore', invalid='ignore'):
        return np.where(published != 0, (computed - published) / np.abs(published), np.nan)


def run_model(args: argparse.Namespace) -> int:
    from msbs_core.rig import load_rig  # the coil model (scipy): imported when the command runs

    rig = load_rig(args.config)
    eq = rig.equilibrium
    table = rig.derivative_table(eq)
    if not (np.all(np.isfinite(eq)) and np.all(np.isfinite(table.si))):
        raise InputError(f'{rig.spec.path}: the equilibrium or the derivative table is not finite (a magnet on a '
                         'winding?); expected a rig whose loops do not touch')
    a, b = rig.state_space(table)
    missing = missing_dofs(table.current_gain)
    if table.paper is None:
        return _print_si(args, rig, eq, table, a, b, missing)
    published = load_table3().paper
    rel = _relative_error(table.paper, published)
    if args.json:
        out = {
            'config': rig.spec.path,
            'equilibrium': dict(zip(('x', 'y', 'z', 'roll', 'pitch', 'yaw'), map(float, eq))),
            'missing_dofs': missing,
            'derivatives': {
                'rows': list(ROWS), 'columns': list(COLUMNS), 'frame': 'paper Table 3 (z up, X/Y as printed)',
                'units': 'gf or gf*cm per 10 mm / 10 deg / 20 A',
                'values': table.paper.tolist(), 'published': published.tolist(),
                'relative_error': [[None if np.isnan(v) else float(v) for v in row] for row in rel],
            },
            'derivatives_si': {'rows': ['x', 'y', 'z', 'rot_x', 'rot_y', 'rot_z', *rig.coil_names],
                               'columns': ['Fx', 'Fy', 'Fz', 'Mx', 'My', 'Mz'], 'frame': 'REP 103 rig',
                               'values': table.si.tolist()},
            'state_space': {'states': ['x', 'y', 'z', 'rot_x', 'rot_y', 'rot_z', 'vx', 'vy', 'vz', 'wx', 'wy', 'wz'],
                            'inputs': list(rig.coil_names), 'A': a.tolist(), 'B': b.tolist()},
            'earnshaw_trace_N_per_m': float(np.trace(table.stiffness[:3, :3])),
        }
        json.dump(out, sys.stdout, indent=1)
        print()
        return 0
    print(f'rig: {rig.spec.path}')
    print(f'zero-current weight equilibrium (REP 103 rig frame): x {eq[0] * 1e3:+.3f} mm, y {eq[1] * 1e3:+.3f} mm, '
          f'z {eq[2] * 1e3:+.3f} mm, roll {np.degrees(eq[3]):+.4f} deg, pitch {np.degrees(eq[4]):+.4f} deg, '
          f'yaw {np.degrees(eq[5]):+.4f} deg   (paper: 40 mm below the centre)')
    k = table.stiffness
    print(f'Earnshaw: dFx/dx + dFy/dy + dFz/dz = {np.trace(k[:3, :3]):.3e} N/m '
          f'(terms {k[0, 0]:.3f}, {k[1, 1]:.3f}, {k[2, 2]:.3f})')
    print('\nderivative table, paper frame and units (gf, gf*cm per 10 mm / 10 deg / 20 A): '
          'computed | Table 3 | relative error')
    print(f'{"":6}' + ''.join(f'{c:>28}' for c in COLUMNS))
    for i, r in enumerate(ROWS):
        cells = []
        for j in range(6):
            e = '' if np.isnan(rel[i, j]) else f'{rel[i, j] * 100:+.1f}%'
            cells.append(f'{table.paper[i, j]:>9.3f} {published[i, j]:>9.3f} {e:>7}')
        print(f'{r:6}' + ' '.join(f'{c:>27}' for c in cells))
    for row, col, printed, corrected, why in MISPRINTS:
        print(f'note: Table 3 {row} {col} prints {printed}; read as {corrected} ({why}).')
    np.set_printoptions(precision=5, suppress=False, linewidth=150)
    print('\nstate space (SI): x = [dx dy dz rx ry rz vx vy vz wx wy wz], u = coil currents (A)')
    print('A[6:, :6] (accelerations per pose deviation):')
    print(a[6:, :6])
    print('B[6:, :] (accelerations per ampere):')
    print(b[6:, :])
    _print_controllability(missing)
    return 0


def _print_controllability(missing: list[str]) -> None:
    if missing:
        print(f'\nnot controllable: the coil currents produce no {" and no ".join(missing)} (rank of B '
              f'{6 - len(missing)} < 6); msbs sim and msbs design refuse this rig')
    else:
        print('\ncontrollable: the coil currents span all six wrench components (rank of B = 6)')


def _print_si(args: argparse.Namespace, rig, eq: np.ndarray, table, a: np.ndarray, b: np.ndarray,
              missing: list[str]) -> int:
    """``msbs model`` for a rig of other than 8 coils: the (6 + n_coils) x 6 table in SI, no Table 3 beside it."""
    rows = ['x', 'y', 'z', 'rot_x', 'rot_y', 'rot_z', *rig.coil_names]
    cols = ['Fx', 'Fy', 'Fz', 'Mx', 'My', 'Mz']
    k = table.stiffness
    if args.json:
        out = {'config': rig.spec.path, 'n_coils': rig.n_coils,
               'equilibrium': dict(zip(units.POSE_NAMES, map(float, eq))), 'missing_dofs': missing,
               'bias_currents_A': dict(zip(rig.coil_names, map(float, rig.bias_currents), strict=True)),
               'derivatives_si': {'rows': rows, 'columns': cols, 'frame': 'REP 103 rig',
                                  'units': 'N/m, N m/m, N/rad, N m/rad, N/A, N m/A', 'values': table.si.tolist()},
               'state_space': {'states': ['x', 'y', 'z', 'rot_x', 'rot_y', 'rot_z', 'vx', 'vy', 'vz', 'wx', 'wy',
                                          'wz'], 'inputs': list(rig.coil_names), 'A': a.tolist(), 'B': b.tolist()},
               'earnshaw_trace_N_per_m': float(np.trace(k[:3, :3]))}
        json.dump(out, sys.stdout, indent=1)
        print()
        return 0
    print(f'rig: {rig.spec.path} ({rig.n_coils} coils, {len(rig.spec.magnets)} permanent magnets, '
          f'{len(rig.spec.model_magnets)} model magnets)')
    what = 'zero-current weight equilibrium' if rig.spec.magnets else 'operating point (no permanent magnets)'
    print(f'{what} (REP 103 rig frame): x {eq[0] * 1e3:+.3f} mm, y {eq[1] * 1e3:+.3f} mm, '
          f'z {eq[2] * 1e3:+.3f} mm, roll {np.degrees(eq[3]):+.4f} deg, pitch {np.degrees(eq[4]):+.4f} deg, '
          f'yaw {np.degrees(eq[5]):+.4f} deg')
    if not rig.spec.magnets:
        print('bias currents holding the weight there (A): '
              + ', '.join(f'{n} {v:+.3f}' for n, v in zip(rig.coil_names, rig.bias_currents, strict=True)))
    print(f'Earnshaw: dFx/dx + dFy/dy + dFz/dz = {np.trace(k[:3, :3]):.3e} N/m '
          f'(terms {k[0, 0]:.3f}, {k[1, 1]:.3f}, {k[2, 2]:.3f})')
    print(f'\nderivative table ({6 + rig.n_coils} x 6), SI, REP 103 rig frame (Table 3\'s layout is for 8 coils): '
          'rows d/dx.. (per m), d/drot.. (per rad), d/dI (per A); columns N, N m')
    print(f'{"":8}' + ''.join(f'{c:>13}' for c in cols))
    for name, row in zip(rows, table.si, strict=True):
        print(f'{name[:8]:8}' + ''.join(f'{v:13.5g}' for v in row))
    np.set_printoptions(precision=5, suppress=False, linewidth=150)
    print('\nstate space (SI): x = [dx dy dz rx ry rz vx vy vz wx wy wz], u = coil currents (A)')
    print('A[6:, :6] (accelerations per pose deviation):')
    print(a[6:, :6])
    print('B[6:, :] (accelerations per ampere):')
    print(b[6:, :])
    _print_controllability(missing)
    return 0


def run_field(args: argparse.Namespace) -> int:
    from msbs_core.rig import load_rig  # the coil model (scipy): imported when the command runs

    rig = load_rig(args.config)
    currents = np.zeros(rig.n_coils)
    for name, amps in args.current_of:
        if name not in rig.coil_names:
            raise InputError(f'--current-of: no coil named {name!r}; coils are {", ".join(rig.coil_names)}')
        try:
            value = float(amps)
        except ValueError:
            raise InputError(f'--current-of {name}: {amps!r} is not a number of amperes') from None
        i = rig.coil_names.index(name)
        limit = rig.spec.coils[i].max_current
        if not np.isfinite(value) or abs(value) > limit:
            raise InputError(f'--current-of {name}: {amps[:40]!r} A is out of range; expected a current within '
                             f'+-{limit:g} A (the coil\'s max_current in {rig.spec.path})')
        currents[i] = value
    with np.errstate(all='ignore'):  # on a loop the closed form divides by zero: reported below, not warned
        b = rig.field(np.array([args.at]), currents)[0]
    if not np.all(np.isfinite(b)):
        raise InputError(f'--at {args.at[0]:g} {args.at[1]:g} {args.at[2]:g}: the field there is not finite '
                         '(the point is on a winding or a magnet\'s loop); expected a point off the windings')
    if args.json:
        json.dump({'point_m': list(args.at), 'B_T': b.tolist(), 'currents_A': dict(zip(rig.coil_names,
                                                                                        currents.tolist()))},
                  sys.stdout)
        print()
    else:
        print(f'B at ({args.at[0]:g}, {args.at[1]:g}, {args.at[2]:g}) m = ({b[0]:.6e}, {b[1]:.6e}, {b[2]:.6e}) T, '
              f'|B| = {np.linalg.norm(b):.6e} T')
    return 0


__all__ = ['register', 'units']
