"""Several nodes of the graph in one process on one executor (what a ROS 2 component container does).

``python -m msbs_ros.nodes.compose JSON [--ros-args ...]``: JSON maps node name -> that node's own
``--ros-args`` (name remap, params files, -p); the trailing arguments are the process's (log level, log files).
"""
from __future__ import annotations

import importlib
import json
import sys

from msbs_ros import topics
from msbs_ros.nodes.spin import run_nodes

#: the node classes a composed process can hold
NODE_CLASSES = {topics.PLANT: 'msbs_ros.nodes.plant:PlantNode',
                topics.LASER_SENSOR: 'msbs_ros.nodes.laser_sensor:LaserSensorNode',
                topics.AMPLIFIER: 'msbs_ros.nodes.amplifier:AmplifierNode',
                topics.CONTROLLER: 'msbs_ros.nodes.controller:ControllerNode'}


def _factory(name: str, cli_args: list[str]):
    module, cls = NODE_CLASSES[name].split(':')
    node_class = getattr(importlib.import_module(module), cls)
    return lambda: node_class(cli_args=cli_args)


def main(argv=None) -> int:
    args = list(sys.argv[1:] if argv is None else argv)
    spec = json.loads(args[0])
    return run_nodes([_factory(name, cli_args) for name, cli_args in spec.items()], ['compose', *args[1:]])


if __name__ == '__main__':
    raise SystemExit(main())
