"""The emulated rig's launch description, in plain Python: which processes, with which parameters and environment.

``msbs launch`` (see :mod:`msbs_ros.launch.cli`) builds a :class:`LaunchOptions`, turns it into process specs
with :func:`graph_processes` and runs them under :class:`~msbs_ros.launch.supervisor.Supervisor`.

Each node gets: ``--ros-args -r __node:=<name>``, the shipped parameter file ``config/params/<name>.yaml``, then
the user's ``--params`` file (later files win), then ``-p mode:=...``, ``-p use_sim_time:=...`` and the
launcher's own overrides (experiment, duration, seed, result file).  The environment of every process carries
``ROS_DOMAIN_ID`` and ``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST`` so a run stays on this host and in its domain.
"""
from __future__ import annotations

import importlib.util
import os
import sys
from dataclasses import dataclass, field
from pathlib import Path

from msbs_core.errors import ConfigError
from msbs_core.paths import config_dir

from msbs_ros import topics

GRAPH_NODES = (topics.PLANT, topics.LASER_SENSOR, topics.CONTROLLER, topics.AMPLIFIER)
EXPERIMENTS = ('step', 'drag', 'hold')
#: what stands behind the controller's topics: 'nodes' (plant, laser_sensor, amplifier as three processes),
#: 'emulated' (one rig node hosting the emulated rig behind the hardware lifecycle), 'device' (the rig node
#: talking to an external device process over UDP; here the device emulator)
RIGS = ('nodes', 'emulated', 'device')
RIG_NODE = 'rig'
DEVICE_EMULATOR = 'device_emulator'
NODE_MODULES = {name: f'msbs_ros.nodes.{name}' for name in (*GRAPH_NODES, topics.EXPERIMENT_DRIVER)}
NODE_MODULES[RIG_NODE] = 'msbs_ros.hardware.node'


@dataclass
class LaunchOptions:
    mode: str = 'lockstep'
    experiment: str | None = None
    duration: float | None = None  #: s of simulated (lockstep) or wall (realtime) time; None: the experiment's
    params: Path | None = None
    domain_id: int | None = None
    seed: int | None = None
    record: Path | None = None
    result_file: Path | None = None
    log_level: str | None = None
    controller: str | None = None  #: controller plugin (entry-point group msbs.controllers); None: params file / pd
    rig: str = 'nodes'  #: see RIGS
    extra_env: dict[str, str] = field(default_factory=dict)


def params_dir() -> Path:
    return config_dir() / 'params'


def default_params_file(node: str) -> Path:
    return params_dir() / f'{node}.yaml'


def domain_id(options: LaunchOptions) -> int:
    value = options.domain_id if options.domain_id is not None else int(os.environ.get('ROS_DOMAIN_ID', '0'))
    if not 0 <= value <= 232:
        raise ConfigError('--domain-id', 'domain_id', f'{value} is out of range', 'an integer 0..232')
    return value


def node_argv(name: str, options: LaunchOptions, overrides: dict[str, str] | None = None) -> list[str]:
    """The command line of one node process."""
    argv = [sys.executable, '-m', NODE_MODULES[name], '--ros-args', '-r', f'__node:={name}']
    shipped = default_params_file(name)
    if shipped.is_file():
        argv += ['--params-file', str(shipped)]
    if options.params is not None:
        argv += ['--params-file', str(options.params)]
    argv += ['-p', f'mode:={options.mode}', '-p', f'use_sim_time:={"true" if options.mode == "lockstep" else "false"}']
    if options.seed is not None and name in (topics.LASER_SENSOR, topics.PLANT, RIG_NODE):
        argv += ['-p', f'seed:={options.seed}']
    for key, value in (overrides or {}).items():
        argv += ['-p', f'{key}:={value}']
    if options.log_level:
        argv += ['--log-level', options.log_level]
    # no log files under ~/.ros/log: a run writes nothing outside its bag / result file
    argv.append('--disable-external-lib-logs')
    return argv


def graph_env(options: LaunchOptions) -> dict[str, str]:
    return {
        'ROS_DOMAIN_ID': str(domain_id(options)),
        'ROS_AUTOMATIC_DISCOVERY_RANGE': 'LOCALHOST',
        'PYTHONUNBUFFERED': '1',
        'RCUTILS_COLORIZED_OUTPUT': '0',
        **options.extra_env,
    }


def check_options(options: LaunchOptions) -> None:
    """Refuse bad options before any process starts (ConfigError naming the option)."""
    from msbs_ros.qos import MODES

    if options.mode not in MODES:
        raise ConfigError('--mode', 'mode', f'{options.mode!r} unknown', ' or '.join(MODES))
    if options.experiment is not None and options.experiment not in EXPERIMENTS:
        raise ConfigError('--experiment', 'experiment', f'{options.experiment!r} unknown', ', '.join(EXPERIMENTS))
    if options.duration is not None and not options.duration > 0:
        raise ConfigError('--duration', 'duration', f'{options.duration} is not > 0', 'seconds > 0')
    if options.params is not None:
        if not Path(options.params).is_file():
            raise ConfigError(str(options.params), '', 'parameter file not found', 'a ROS parameter YAML file')
        from msbs_ros.params import check_params_file, check_params_values

        problems = check_params_file(options.params, declared_parameters())
        if not problems:
            problems = check_params_values(options.params, parameter_specs())
        if problems:
            # rclpy would silently ignore these keys; refuse before any node starts
            prefix = f'{options.params}: '
            raise ConfigError(str(options.params), '', '; '.join(p.removeprefix(prefix) for p in problems),
                              'only the parameters the nodes declare (see config/params/*.yaml)')
    if options.rig not in RIGS:
        raise ConfigError('--rig', 'rig', f'{options.rig!r} unknown', ', '.join(RIGS))
    if options.controller is not None:
        from msbs_core.control import registry as controllers

        if options.controller not in controllers.available():
            raise ConfigError('--controller', 'controller', f'no controller plugin {options.controller!r} '
                              f'(entry-point group {controllers.GROUP})', f'one of {sorted(controllers.available())}')
    if os.environ.get('MSBS_SIM_CONFIG'):
        from msbs_core.sim.run_config import load_run_config

        load_run_config(os.environ['MSBS_SIM_CONFIG'])  # ConfigError naming the file and key
    domain_id(options)


def parameter_specs() -> dict[str, list]:
    """Node name -> its ParamSpec list (types and ranges, to check a params file's values before any start)."""
    from msbs_ros.hardware import node as rig_node
    from msbs_ros.node_defaults import ControllerFactory
    from msbs_ros.nodes import (
        amplifier,
        controller,
        experiment_driver,
        laser_sensor,
        plant,
    )
    from msbs_ros.nodes.base import COMMON_PARAMS

    common = list(COMMON_PARAMS)
    return {
        topics.PLANT: common + list(plant.specs()),
        topics.LASER_SENSOR: common + list(laser_sensor.specs()),
        topics.CONTROLLER: common + list(controller.specs(ControllerFactory())),
        topics.AMPLIFIER: common + list(amplifier.specs()),
        topics.EXPERIMENT_DRIVER: common + list(experiment_driver.SPECS),
        RIG_NODE: common + list(rig_node.specs()),
    }


def declared_parameters() -> dict[str, list[str]]:
    """Node name -> the parameter names it declares (to check a user's params file before anything starts)."""
    from msbs_ros.hardware import node as rig_node
    from msbs_ros.nodes import (
        amplifier,
        controller,
        experiment_driver,
        laser_sensor,
        plant,
    )
    from msbs_ros.nodes.base import COMMON_PARAMS

    common = [p.name for p in COMMON_PARAMS]
    # the controller's specs only need names here; its gains' defaults come from a design we need not run
    ctrl = ['bandwidth_hz', 'damping', 'kp', 'kd', 'setpoint', 'wait_for_driver',
            *(p.name for p in controller.SAFETY_SPECS)]
    return {
        topics.PLANT: common + [p.name for p in plant.specs()],
        topics.LASER_SENSOR: common + [p.name for p in laser_sensor.specs()],
        topics.CONTROLLER: common + ctrl,
        topics.AMPLIFIER: common + [p.name for p in amplifier.specs()],
        topics.EXPERIMENT_DRIVER: common + [p.name for p in experiment_driver.SPECS],
        RIG_NODE: common + [p.name for p in rig_node.specs()],
    }


def device_port(options: LaunchOptions) -> int:
    """UDP port of the device on 127.0.0.1: one per domain id, so two runs never share a device."""
    return 47000 + 2 * domain_id(options)


def recorder_available() -> bool:
    return importlib.util.find_spec('msbs_ros.bag.recorder') is not None


def graph_processes(options: LaunchOptions):
    """ProcessSpec list: the four rig nodes, the experiment driver if an experiment is run, the recorder."""
    from msbs_ros.launch.supervisor import ProcessSpec

    check_options(options)
    experiment = options.experiment
    if experiment is None and options.duration is not None:
        experiment = 'hold'
    wait = 'true' if experiment is not None else 'false'
    specs = []
    if options.rig == 'nodes':
        rig_nodes = GRAPH_NODES
    else:
        rig_nodes = (RIG_NODE, topics.CONTROLLER)
    if options.rig == 'device':
        specs.append(ProcessSpec(DEVICE_EMULATOR, [sys.executable, '-m', 'msbs_ros.hardware.device_emulator',
                                                   '--port', str(device_port(options)),
                                                   *(['--seed', str(options.seed)] if options.seed is not None
                                                     else [])]))
    for name in rig_nodes:
        overrides = {}
        if name in (topics.PLANT, topics.CONTROLLER, RIG_NODE):
            overrides['wait_for_driver'] = wait
        if name == topics.CONTROLLER and options.controller is not None:
            overrides['controller'] = options.controller
        if name == RIG_NODE:
            overrides['implementation'] = options.rig
            if options.rig == 'device':
                overrides['device_port'] = str(device_port(options))
        specs.append(ProcessSpec(name, node_argv(name, options, overrides)))
    if experiment is not None:
        overrides = {'experiment': experiment}
        if options.duration is not None:
            overrides['duration'] = repr(float(options.duration))
        if options.result_file is not None:
            overrides['result_file'] = str(options.result_file)
        specs.append(ProcessSpec(topics.EXPERIMENT_DRIVER,
                                 node_argv(topics.EXPERIMENT_DRIVER, options, overrides)))
    if options.record is not None:
        if not recorder_available():
            raise ConfigError('--record', 'record', 'the bag recorder (msbs_ros.bag.recorder) is not installed')
        # msbs bag record of the experiment's topics -o PATH, with file logging off (launch.record_process)
        argv = [sys.executable, '-m', 'msbs_ros.launch.record_process', str(options.record)]
        if options.mode == 'lockstep':
            argv.append('--use-sim-time')
        if experiment is not None:
            argv += ['--experiment', experiment]
        specs.insert(0, ProcessSpec('recorder', argv))  # first, so it subscribes before the plant starts
    return specs, experiment
