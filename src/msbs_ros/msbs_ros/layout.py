"""``msbs layout [--rig RIG.yaml] [--namespace NS] -o FILE.json``: the Foxglove layout for a run's rig.

The shipped layout (``config/foxglove/msbs.json``) plots the paper rig's eight coil currents.  A rig of another
coil count needs one line per coil: this writes the shipped layout with the currents panel rebuilt from the rig
file's coils (``effort[i]`` labelled with the coil's name, in current order, as :func:`msbs_ros.topics.coil_names`
gives them), and, for ``--namespace``, every topic of the graph moved into the namespace as ``msbs launch
--namespace`` moves it (``/diagnostics`` and ``/rosout`` stay global).  For the paper rig without a namespace the
result is the shipped layout itself.
"""
from __future__ import annotations

import argparse
import copy
import json
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from msbs_core.paths import config_dir

from msbs_ros import topics

__all__ = ['CURRENTS_PANEL', 'build_layout', 'register', 'shipped_layout']

#: the panel of the shipped layout that plots one line per coil
CURRENTS_PANEL = 'Plot!currents'


def shipped_layout() -> dict[str, Any]:
    return json.loads((config_dir() / 'foxglove' / 'msbs.json').read_text())


def _moved(name: str, ns: str) -> str:
    """A topic name (or a message path starting with one) inside namespace ``ns`` ('' for the root)."""
    if not ns or not name.startswith('/msbs/'):
        return name
    return ns + name


def _walk(node: Any, ns: str) -> Any:
    if isinstance(node, dict):
        return {_moved(k, ns) if isinstance(k, str) else k: _walk(v, ns) for k, v in node.items()}
    if isinstance(node, list):
        return [_walk(v, ns) for v in node]
    if isinstance(node, str):
        return _moved(node, ns)
    return node


def build_layout(coil_names: Sequence[str], namespace: str = '') -> dict[str, Any]:
    """The shipped layout with one currents line per coil of ``coil_names``, its topics in ``namespace``
    ('' or an absolute name such as '/rig2')."""
    layout = copy.deepcopy(shipped_layout())
    panel = layout['configById'][CURRENTS_PANEL]
    template = dict(panel['paths'][0])
    panel['paths'] = [{**template, 'value': f'{topics.sampled(topics.COIL_CURRENTS)}.effort[{i}]', 'label': name}
                      for i, name in enumerate(coil_names)]
    return _walk(layout, namespace.rstrip('/'))


def _layout(args: argparse.Namespace) -> int:
    from msbs_core.errors import ConfigError
    from msbs_core.rig import load_rig

    from msbs_ros.launch.graph import LaunchOptions, namespace

    try:
        names = load_rig(args.rig).coil_names if args.rig else topics.coil_names(_run_config())
        ns = namespace(LaunchOptions(namespace=args.namespace))
    except ConfigError as exc:
        print(f'msbs layout: error: {exc}')
        return 2
    text = json.dumps(build_layout(names, ns), indent=2) + '\n'
    out = Path(args.output)
    try:
        out.write_text(text)
    except OSError as exc:
        print(f'msbs layout: error: {out}: cannot write: {exc.strerror}')
        return 2
    print(f'{out}: Foxglove layout for {len(names)} coils ({", ".join(names)})'
          + (f' in namespace {ns}' if ns else ''))
    return 0


def _run_config():
    from msbs_ros.node_defaults import run_config

    return run_config()


def register(subparsers) -> None:
    p = subparsers.add_parser('layout', help='write the Foxglove layout for a rig (one currents line per coil)',
                              description='Write the shipped Foxglove layout with its currents panel rebuilt for '
                              'the rig\'s coils (and its topics in a namespace): open it in Foxglove beside a run '
                              'or a bag of that rig.')
    p.add_argument('--rig', default=None, metavar='RIG.yaml',
                   help='rig file (default: the run configuration\'s, $MSBS_SIM_CONFIG or the shipped one)')
    p.add_argument('--namespace', default=None, metavar='NS', help='the run\'s msbs launch --namespace')
    p.add_argument('-o', '--output', required=True, metavar='FILE.json', help='where to write the layout')
    p.set_defaults(func=_layout)
