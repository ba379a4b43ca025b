"""The `msbs` command: one entry point for the core tools (model, field, sim) and the ROS tools."""
import sys


def main(argv: list[str] | None = None) -> int:
    from msbs_core.cli.main import main as core_main
    return core_main(sys.argv[1:] if argv is None else argv)


if __name__ == '__main__':
    sys.exit(main())
