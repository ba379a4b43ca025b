"""The ``msbs`` command line (``main.py``); each subcommand module has ``register(subparsers: Subcommands)``."""
from __future__ import annotations

import argparse
from typing import Any, Protocol


class Subcommands(Protocol):
    """What a subcommand's ``register`` uses of ``ArgumentParser.add_subparsers()``'s result."""

    def add_parser(self, name: str, **kwargs: Any) -> argparse.ArgumentParser: ...
