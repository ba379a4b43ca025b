"""The `msbs` command: the core tools (model, field, sim) plus the ROS tools (run, launch, bag)."""
from __future__ import annotations

import sys
from collections.abc import Sequence

#: ROS-side subcommands: modules exposing register(subparsers); imported lazily by the core CLI
ROS_COMMANDS = ('msbs_ros.launch.cli', 'msbs_ros.bag.cli', 'msbs_ros.clients.sim_ctl', 'msbs_ros.clients.lifecycle',
                'msbs_ros.layout')


def main(argv: Sequence[str] | None = None) -> int:
    from msbs_core.cli.main import main as core_main
    return core_main(sys.argv[1:] if argv is None else argv, extra_modules=ROS_COMMANDS)


if __name__ == '__main__':
    sys.exit(main())
