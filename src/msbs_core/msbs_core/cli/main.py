"""The `msbs` command line. Subcommands live in their own modules; each exposes ``register(subparsers)``
which adds its parser and ``set_defaults(func=handler)``; a handler takes the parsed args and returns an exit
code.  Errors the project raises on purpose (:class:`msbs_core.errors.MsbsError`) and usage errors become one
line on stderr and exit code 2, never a traceback; option values are checked by :mod:`msbs_core.cli.args`
before anything runs.
"""
from __future__ import annotations

import argparse
import importlib
import sys
from collections.abc import Sequence

from msbs_core.errors import MsbsError

#: core subcommands (no ROS needed): module paths exposing register(subparsers)
CORE_COMMANDS = ('msbs_core.cli.model', 'msbs_core.cli.identify', 'msbs_core.cli.sim', 'msbs_core.cli.design')


class OneLineParser(argparse.ArgumentParser):
    """argparse with its usage errors on one line (like every other error of the CLI), exit code 2."""

    def error(self, message: str):  # type: ignore[override]
        self.exit(2, f'{self.prog}: error: {" ".join(message.split())} (see {self.prog} --help)\n')


def build_parser(extra_modules: Sequence[str] = ()) -> argparse.ArgumentParser:
    parser = OneLineParser(prog='msbs', description='Magnetic suspension and balance system simulator.')
    sub = parser.add_subparsers(dest='command', metavar='COMMAND', required=True)
    for name in (*CORE_COMMANDS, *extra_modules):
        try:
            module = importlib.import_module(name)
        except ModuleNotFoundError as exc:
            if exc.name is not None and name.startswith(exc.name):
                continue  # that part of the CLI is not installed / not written yet
            raise
        module.register(sub)
    return parser


def main(argv: Sequence[str] | None = None, extra_modules: Sequence[str] = ()) -> int:
    parser = build_parser(extra_modules)
    args = parser.parse_args(sys.argv[1:] if argv is None else list(argv))
    try:
        return int(args.func(args) or 0)
    except MsbsError as exc:
        print(f'msbs {args.command}: error: {exc}', file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        return 130
    except BrokenPipeError:  # e.g. `msbs model | head`
        sys.stderr.close()
        return 0


def model_main() -> int:
    return main(['model', *sys.argv[1:]])
