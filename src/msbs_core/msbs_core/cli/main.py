"""Command-line front end of the core: `msbs model`, `msbs field`, `msbs sim`."""
import sys


def main(argv: list[str] | None = None) -> int:
    print('msbs: not yet implemented', file=sys.stderr)
    return 2


def model_main() -> int:
    return main(['model', *sys.argv[1:]])
