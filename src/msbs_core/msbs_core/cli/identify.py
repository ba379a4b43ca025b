"""`msbs identify`: fit the symmetric rig layout to a derivative table and write a rig file."""
from __future__ import annotations

import argparse
import json
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np
import yaml

from msbs_core import units
from msbs_core.cli import Subcommands
from msbs_core.cli import args as args_
from msbs_core.errors import ConfigError, InputError
from msbs_core.paths import default_rig_file
from msbs_core.rig import identify as ident
from msbs_core.rig.paper import load_table3
from msbs_core.yaml_input import load_yaml

ROWS = units.PAPER_ROWS
COLUMNS = units.PAPER_COLUMNS


def register(sub: Subcommands) -> None:
    p = sub.add_parser('identify', help='fit the rig geometry to a derivative table (default: Table 3)',
                       description='Fit the symmetric rig layout (large-magnet separation, model-magnet spacing '
                                   'and offset, two mirror-symmetric coil groups) to a Table-3-format derivative '
                                   'table with the weight-equilibrium constraint, print the per-entry residuals '
                                   'and optionally write a rig file.')
    p.add_argument('--table', help='Table-3-format YAML (paper frame and units; default config/paper_table3.yaml)')
    p.add_argument('--free', nargs='+', default=['pm_half_separation', 'magnet_half_spacing', 'magnet_offset_z',
                                                 'upper.x', 'upper.y', 'upper.z', 'lower.x', 'lower.y',
                                                 'lower.z'],
                   choices=ident.PARAMETERS, metavar='PARAM',
                   help=f'parameters to fit (of {", ".join(ident.PARAMETERS)})')
    p.add_argument('--equilibrium-z', type=args_.number(-1.0, 1.0, 'm'), default=-0.040,
                   help='CoM height at zero current, m (within +-1)')
    p.add_argument('-o', '--output', help='write the fitted rig here (YAML; never overwrites)')
    p.add_argument('--json', action='store_true', help='machine-readable output')
    p.set_defaults(func=run)


def rig_document(geometry: ident.SymmetricGeometry, template: Path | None = None) -> dict:
    """A rig file (as a dict) with the fitted geometry, other settings taken from ``template`` (the shipped rig)."""
    doc = load_yaml(template or default_rig_file(), 'rig YAML file')
    rig = doc['rig']
    rig['turns_factor'] = float(geometry.turns_factor)
    coils = ident.SymmetricGeometry.coil_loops(geometry)
    rig['electromagnets']['coils'] = [
        {'name': f'coil{i}', 'center': [float(v) for v in c], 'axis': [float(v) for v in a]}
        for i, (c, a) in enumerate(zip(coils.centers, coils.axes))]
    h = float(geometry.pm_half_separation)
    rig['permanent_magnets'][0]['center'] = [0.0, 0.0, h]
    rig['permanent_magnets'][1]['center'] = [0.0, 0.0, -h]
    d, zm = float(geometry.magnet_half_spacing), float(geometry.magnet_offset_z)
    rig['model']['magnets'][0]['center'] = [d, 0.0, zm]
    rig['model']['magnets'][1]['center'] = [-d, 0.0, zm]
    rig['model']['equilibrium_guess'] = [0.0, 0.0, float(geometry.equilibrium_z)]
    return doc


def _write(path: Path, text: str) -> None:
    try:
        path.write_text(text)
    except OSError as exc:
        raise InputError(f'-o {path}: cannot write ({exc.strerror or exc})') from None


def run(args: argparse.Namespace) -> int:
    if args.output is not None:
        if Path(args.output).exists():
            raise ConfigError(args.output, '', 'exists already, not overwriting', 'a new file name')
        args_.new_output(args.output, '-o')
    target = load_table3(Path(args.table) if args.table else None)
    if not np.isfinite(args.equilibrium_z):
        raise InputError(f'--equilibrium-z must be finite, got {args.equilibrium_z}')
    start = replace(ident.PAPER_START, equilibrium_z=args.equilibrium_z)
    result = ident.identify(target.si, start, free=args.free)
    paper = units.si_table_to_paper(result.table)
    if args.output:
        _write(Path(args.output), '# written by `msbs identify` (msbs_core.rig.identify): geometry fitted to '
               f'{args.table or "config/paper_table3.yaml"}\n'
               + yaml.safe_dump(rig_document(result.geometry), sort_keys=False))
    if args.json:
        json.dump({'parameters': dict(zip(result.names, map(float, result.values))),
                   'geometry': result.geometry.as_dict(), 'table_paper': paper.tolist(),
                   'relative_residual': result.relative.tolist(), 'weight_error': result.weight_error,
                   'equilibrium_z': result.equilibrium_z, 'output': args.output}, sys.stdout, indent=1)
        print()
        return 0
    print('fitted parameters (SI):')
    for n, v in zip(result.names, result.values):
        print(f'  {n:20s} {v:+.9f}')
    print(f'zero-current equilibrium z = {result.equilibrium_z * 1e3:.4f} mm; weight error {result.weight_error:.2e}')
    print('fitted table vs target, paper frame and units: relative error for non-zero targets, the fitted value '
          '(gf, gf*cm) for zero ones:')
    print(f'{"":6}' + ''.join(f'{c:>10}' for c in COLUMNS))
    published = target.paper
    for i, r in enumerate(ROWS):
        cells = [f'{(paper[i, j] - published[i, j]) / abs(published[i, j]) * 100:+9.2f}%' if published[i, j] != 0
                 else f'{paper[i, j]:10.1e}' for j in range(6)]
        print(f'{r:6}' + ''.join(cells))
    if args.output:
        print(f'rig written to {args.output}')
    return 0
