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
import math
import os
import secrets
import sys
from dataclasses import dataclass, field
from pathlib import Path

from msbs_core.errors import ConfigError
from msbs_core.paths import config_dir

from msbs_ros import topics

GRAPH_NODES = (topics.PLANT, topics.LASER_SENSOR, topics.CONTROLLER, topics.AMPLIFIER)
EXPERIMENTS = ('step', 'drag', 'hold')
#: what stands behind the controller's topics: 'nodes' (plant, laser_sensor, amplifier as three processes),
#: 'composed' (the same three nodes in one process, one executor), 'single' (those three and the controller in one
#: process), 'emulated' (one rig node hosting the emulated rig behind the hardware lifecycle), 'device' (the rig
#: node talking to an external device process over UDP)
RIGS = ('nodes', 'composed', 'single', 'emulated', 'device')
#: the topology each mode runs when --rig is not given (README: why)
DEFAULT_RIG = {'lockstep': 'nodes', 'realtime': 'composed'}
RIG_PROCESS = 'rig_nodes'  #: the process name of the composed plant, laser_sensor and amplifier
#: SCHED_FIFO priority of the chain's processes per mode (README: why realtime asks for it)
DEFAULT_PRIORITY = {'lockstep': 0, 'realtime': 10}
CHAIN_NODES = (topics.PLANT, topics.LASER_SENSOR, topics.CONTROLLER, topics.AMPLIFIER, 'rig')
RIG_NODE = 'rig'
DEVICE_EMULATOR = 'device_emulator'
NODE_MODULES = {name: f'msbs_ros.nodes.{name}' for name in (*GRAPH_NODES, topics.EXPERIMENT_DRIVER)}
NODE_MODULES[RIG_NODE] = 'msbs_ros.hardware.node'
#: the node classes a composed process can hold
NODE_CLASSES = {topics.PLANT: 'msbs_ros.nodes.plant:PlantNode',
                topics.LASER_SENSOR: 'msbs_ros.nodes.laser_sensor:LaserSensorNode',
                topics.AMPLIFIER: 'msbs_ros.nodes.amplifier:AmplifierNode',
                topics.CONTROLLER: 'msbs_ros.nodes.controller:ControllerNode'}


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
    rig: str | None = None  #: see RIGS; None: DEFAULT_RIG of the mode
    rtf: float = 0.0  #: lockstep pacing: real-time factor (0: as fast as it can)
    #: SCHED_FIFO priority of the chain's processes; None: DEFAULT_PRIORITY of the mode
    realtime_priority: int | None = None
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


def node_ros_args(name: str, options: LaunchOptions, overrides: dict[str, str] | None = None) -> list[str]:
    """The ``--ros-args ...`` of one node: its name, the shipped and the user's params files, mode, sim time
    (both modes: the plant's /clock), seed and the launcher's overrides."""
    args = ['--ros-args', '-r', f'__node:={name}']
    shipped = default_params_file(name)
    if shipped.is_file():
        args += ['--params-file', str(shipped)]
    if options.params is not None:
        args += ['--params-file', str(options.params)]
    args += ['-p', f'mode:={options.mode}', '-p', 'use_sim_time:=true']
    if options.seed is not None and name in (topics.LASER_SENSOR, RIG_NODE):
        args += ['-p', f'seed:={options.seed}']
    for key, value in (overrides or {}).items():
        args += ['-p', f'{key}:={value}']
    return args


def _process_args(options: LaunchOptions) -> list[str]:
    # no log files under ~/.ros/log: a run writes nothing outside its bag / result file
    return ['--ros-args', *(['--log-level', options.log_level] if options.log_level else []),
            '--disable-external-lib-logs']


def node_argv(name: str, options: LaunchOptions, overrides: dict[str, str] | None = None) -> list[str]:
    """The command line of one node process."""
    return [sys.executable, '-m', NODE_MODULES[name], *node_ros_args(name, options, overrides),
            *_process_args(options)[1:]]


def composed_argv(nodes: dict[str, dict[str, str]], options: LaunchOptions) -> list[str]:
    """The command line of one process holding several nodes on one executor (``msbs_ros.launch.compose``);
    ``nodes``: name -> the launcher's overrides for it."""
    import json

    spec = {name: node_ros_args(name, options, overrides) for name, overrides in nodes.items()}
    return [sys.executable, '-m', 'msbs_ros.launch.compose', json.dumps(spec), *_process_args(options)]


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
    _check_values(options)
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
    if options.rig is not None and options.rig not in RIGS:
        raise ConfigError('--rig', 'rig', f'{options.rig!r} unknown', ', '.join(RIGS))
    rtf = options.rtf
    if isinstance(rtf, bool) or not isinstance(rtf, (int, float)) or not math.isfinite(rtf) or not 0 <= rtf <= 1000:
        raise ConfigError('--rtf', 'rtf', f'{rtf!r} is not a real-time factor', 'a number in [0, 1000] (0: as fast as '
                          'the graph can)')
    prio = options.realtime_priority
    if prio is not None and (isinstance(prio, bool) or not isinstance(prio, int) or not 0 <= prio <= 98):
        raise ConfigError('--realtime-priority', 'realtime_priority', f'{prio!r} is not a priority',
                          'an integer 0..98 (0: normal scheduling)')
    if rtf and options.mode != 'lockstep':
        raise ConfigError('--rtf', 'rtf', f'pacing ({rtf:g}) is for lockstep mode', '--mode lockstep (realtime always '
                          'runs at 1)')
    if options.controller is not None:
        from msbs_core.control import registry as controllers

        if options.controller not in controllers.available():
            raise ConfigError('--controller', 'controller', f'no controller plugin {options.controller!r} '
                              f'(entry-point group {controllers.GROUP})', f'one of {sorted(controllers.available())}')
    if os.environ.get('MSBS_SIM_CONFIG'):
        from msbs_core.sim.run_config import load_run_config

        load_run_config(os.environ['MSBS_SIM_CONFIG'])  # ConfigError naming the file and key
    domain_id(options)


def _check_values(options: LaunchOptions) -> None:
    """Durations, seeds, log level and output paths, as the command line checks them (for a LaunchOptions built
    in code too); ConfigError naming the option."""
    import math

    from msbs_core.cli import args as cli_args
    from msbs_core.errors import InputError
    from msbs_core.sim.run_config import MAX_DURATION

    d = options.duration
    if d is not None and (isinstance(d, bool) or not isinstance(d, (int, float)) or not math.isfinite(d)
                          or not 0 < d <= MAX_DURATION):
        raise ConfigError('--duration', 'duration', f'{d} is out of range', f'seconds in (0, {MAX_DURATION:g}]')
    s = options.seed
    if s is not None and (isinstance(s, bool) or not isinstance(s, int) or not 0 <= s <= cli_args.SEED_MAX):
        raise ConfigError('--seed', 'seed', f'{s} is out of range', f'an integer in [0, {cli_args.SEED_MAX}]')
    if options.log_level is not None and str(options.log_level).lower() not in cli_args.LOG_LEVELS:
        raise ConfigError('--log-level', 'log_level', f'{str(options.log_level)[:40]!r} unknown',
                          ', '.join(cli_args.LOG_LEVELS))
    try:
        if options.record is not None:
            cli_args.new_output(options.record, '--record', make_parents=True)
        if options.result_file is not None:
            cli_args.output_file(options.result_file, '--result', ('.npz',))
    except InputError as exc:
        option = str(exc).split(' ', 1)[0]
        raise ConfigError(option, '', str(exc).split(' ', 1)[1]) from None


def parameter_specs() -> dict[str, list]:
    """Node name -> its ParamSpec list (types and ranges, to check a params file's values before any start)."""
    from msbs_ros.hardware import node as rig_node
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
        topics.CONTROLLER: common + list(controller.specs()),
        topics.AMPLIFIER: common + list(amplifier.specs()),
        topics.EXPERIMENT_DRIVER: common + list(experiment_driver.SPECS),
        RIG_NODE: common + list(rig_node.specs()),
    }


def declared_parameters() -> dict[str, list[str]]:
    """Node name -> the parameter names it declares (to check a user's params file before anything starts)."""
    return {node: [p.name for p in specs] for node, specs in parameter_specs().items()}


def device_port(options: LaunchOptions) -> int:
    """UDP port of the device on 127.0.0.1: one per domain id, so two runs never share a device."""
    return 47000 + 2 * domain_id(options)


def recorder_available() -> bool:
    return importlib.util.find_spec('msbs_ros.bag.recorder') is not None


def graph_processes(options: LaunchOptions):
    """ProcessSpec list: the rig (as ``options.rig`` says), the controller, the experiment driver if an experiment
    is run, the recorder if asked; and the experiment's name (None: run until stopped)."""
    from msbs_ros.launch.supervisor import ProcessSpec

    check_options(options)
    rig = options.rig or DEFAULT_RIG[options.mode]
    priority = options.realtime_priority if options.realtime_priority is not None else DEFAULT_PRIORITY[options.mode]
    experiment = options.experiment
    if experiment is None and options.duration is not None:
        experiment = 'hold'
    wait = 'true' if experiment is not None else 'false'

    run_id = secrets.token_hex(8)  # the plant's ready message carries it: the driver trusts only its own plant

    def overrides_of(name: str) -> dict[str, str]:
        out = {'run_id': run_id} if name in (topics.PLANT, topics.AMPLIFIER, RIG_NODE, topics.EXPERIMENT_DRIVER) else {}
        if name in (topics.PLANT, topics.CONTROLLER, RIG_NODE):
            out['wait_for_driver'] = wait
        if name in (topics.PLANT, RIG_NODE) and options.rtf:
            out['rtf'] = repr(float(options.rtf))
        if name == topics.CONTROLLER and options.controller is not None:
            out['controller'] = options.controller
        if name in CHAIN_NODES and priority:
            out['realtime_priority'] = str(priority)
        elif name == topics.EXPERIMENT_DRIVER and priority > 1:
            out['realtime_priority'] = str(priority // 2)  # the observer keeps up, below the chain
        if name == RIG_NODE:
            out['implementation'] = rig
            if rig == 'device':
                out['device_port'] = str(device_port(options))
        return out

    specs = []
    if rig == 'device':
        specs.append(ProcessSpec(DEVICE_EMULATOR, [sys.executable, '-m', 'msbs_ros.hardware.device_emulator',
                                                   '--port', str(device_port(options)),
                                                   *(['--seed', str(options.seed)] if options.seed is not None
                                                     else [])]))
    if rig == 'nodes':
        for name in GRAPH_NODES:
            specs.append(ProcessSpec(name, node_argv(name, options, overrides_of(name))))
    elif rig in ('composed', 'single'):
        rig_nodes = (topics.PLANT, topics.LASER_SENSOR, topics.AMPLIFIER)
        if rig == 'single':
            rig_nodes = (topics.CONTROLLER, *rig_nodes)
        specs.append(ProcessSpec(RIG_PROCESS, composed_argv({n: overrides_of(n) for n in rig_nodes}, options)))
        if rig == 'composed':
            specs.append(ProcessSpec(topics.CONTROLLER, node_argv(topics.CONTROLLER, options,
                                                                  overrides_of(topics.CONTROLLER))))
    else:
        for name in (RIG_NODE, topics.CONTROLLER):
            specs.append(ProcessSpec(name, node_argv(name, options, overrides_of(name))))
    if experiment is not None:
        overrides = {**overrides_of(topics.EXPERIMENT_DRIVER), 'experiment': experiment}
        if options.duration is not None:
            overrides['duration'] = repr(float(options.duration))
        if options.result_file is not None:
            overrides['result_file'] = str(options.result_file)
        specs.append(ProcessSpec(topics.EXPERIMENT_DRIVER,
                                 node_argv(topics.EXPERIMENT_DRIVER, options, overrides)))
    if options.record is not None:
        if not recorder_available():
            raise ConfigError('--record', 'record', 'the bag recorder (msbs_ros.bag.recorder) is not installed')
        # msbs bag record of the experiment's topics -o PATH, with file logging off (launch.record_process); log
        # times in simulated time in lockstep, on the wall clock in realtime (where simulated time follows it)
        argv = [sys.executable, '-m', 'msbs_ros.launch.record_process', str(options.record)]
        if options.mode == 'lockstep':
            argv.append('--use-sim-time')
        if experiment is not None:
            argv += ['--experiment', experiment]
        # an observer of a SCHED_FIFO chain keeps up only under SCHED_FIFO itself (below the chain)
        env = {'MSBS_REALTIME_PRIORITY': str(priority // 2)} if priority > 1 else {}
        specs.insert(0, ProcessSpec('recorder', argv, env))  # first, so it subscribes before the plant starts
    return specs, experiment
