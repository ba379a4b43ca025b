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
import re
import secrets
import sys
from dataclasses import dataclass, field
from pathlib import Path

from msbs_core.errors import ConfigError
from msbs_core.paths import config_dir

from msbs_ros import topics
from msbs_ros.launch import partial
from msbs_ros.process import PRIORITY_ENV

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
DEVICE_EMULATOR = 'device_emulator'
#: the process that drives the rig node's lifecycle (configure, activate) at start (launch/lifecycle_manager.py)
LIFECYCLE_MANAGER = 'lifecycle_manager'
#: s the lifecycle manager waits for the rig node's transitions in all (a device's connect is start_timeout)
LIFECYCLE_TIMEOUT = 90.0
#: s the lifecycle manager waits for the controller before it activates the rig node anyway
PEERS_WAIT = 30.0
NODE_MODULES = {name: f'msbs_ros.nodes.{name}' for name in (*GRAPH_NODES, topics.EXPERIMENT_DRIVER)}
NODE_MODULES[topics.RIG_NODE] = 'msbs_ros.hardware.node'
NODE_MODULES[topics.SCENE_NODE] = 'msbs_ros.nodes.scene'
LIVE_VIEW = 'live_view'
NODE_MODULES[LIVE_VIEW] = 'msbs_ros.nodes.live_view'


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
    cpu_latency_hold: bool = True  #: realtime chain nodes hold /dev/cpu_dma_latency at 0 us
    force: bool = False  #: realtime: run on when the preflight (plant or rig node) finds the round trip over budget
    quiet: bool = False  #: no progress lines from the experiment driver while the run goes
    scene: bool = True  #: start the scene node (MarkerArray for RViz / Foxglove)
    namespace: str | None = None  #: ROS namespace of every node ('rig2' or '/rig2'; None: the root namespace)
    foxglove: int | None = None  #: port of the Foxglove live view (0: any free port); None: no live view
    foxglove_host: str | None = None  #: address the live view binds; None: 127.0.0.1 (a given one may be remote)
    extra_env: dict[str, str] = field(default_factory=dict)
    #: --only: the nodes this launch runs (launch.partial.parse_only); None: the whole graph
    only: frozenset[str] | None = None
    run_id: str | None = None  #: the run id both sides of a partial launch share; None: a fresh one
    peer_timeout: float = 5.0  #: s of silence on a topic from the other side after which a partial launch ends
    discovery: str = 'localhost'  #: launch.partial.DISCOVERY
    peers: tuple[str, ...] = ()  #: ROS_STATIC_PEERS
    #: --rig device: the device's IP address off this host (explicit; no local device emulator); None: loopback
    device_host: str | None = None


def share_dir() -> Path:
    """The shipped ROS configuration (``params/``, ``foxglove/``): the repository's ``config/`` in an editable
    install, else ``share/msbs_ros/config`` of the colcon install (ament index) or of the pip install (prefix)."""
    repo = config_dir()
    if (repo / 'params').is_dir():
        return repo
    try:
        from ament_index_python.packages import PackageNotFoundError, get_package_share_directory

        share = Path(get_package_share_directory('msbs_ros')) / 'config'
        if share.is_dir():
            return share
    except (ImportError, PackageNotFoundError, ValueError):
        pass
    share = Path(sys.prefix) / 'share' / 'msbs_ros' / 'config'
    if share.is_dir():
        return share
    raise ConfigError(str(repo / 'params'), '', 'the shipped ROS parameter files are not installed (looked in the '
                      f'repository, the ament index and {share})', 'an editable, colcon or pip install of msbs_ros')


def params_dir() -> Path:
    return share_dir() / 'params'


def default_params_file(node: str) -> Path:
    return params_dir() / f'{node}.yaml'


NAMESPACE = re.compile(r'^/?[A-Za-z][A-Za-z0-9_]*(/[A-Za-z][A-Za-z0-9_]*)*$')


def namespace(options: LaunchOptions) -> str:
    """The absolute namespace of the graph's nodes ('' for the root); ConfigError if it is not a ROS name."""
    ns = options.namespace
    if ns is None or ns in ('', '/'):
        return ''
    if not isinstance(ns, str) or len(ns) > 200 or not NAMESPACE.match(ns) or '__' in ns:
        raise ConfigError('--namespace', 'namespace', f'{str(ns)[:60]!r} is not a ROS namespace',
                          'names of letters, digits and _ separated by /, each starting with a letter')
    return topics.absolute_namespace(ns)


def chain_priority(options: LaunchOptions) -> int:
    """SCHED_FIFO priority of the chain's processes (0: normal scheduling): ``--realtime-priority`` or the mode's
    default.  The recorder, the device emulator and a partial launch's peer watch run at it too."""
    return options.realtime_priority if options.realtime_priority is not None else DEFAULT_PRIORITY[options.mode]


def priority_env(priority: int) -> dict[str, str]:
    """The environment that puts a helper process (not a node: no ``realtime_priority`` parameter) under
    SCHED_FIFO ``priority`` (:func:`msbs_ros.process.take_priority`); empty for 0."""
    return {PRIORITY_ENV: str(priority)} if priority else {}


def domain_id(options: LaunchOptions) -> int:
    value = options.domain_id if options.domain_id is not None else int(os.environ.get('ROS_DOMAIN_ID', '0'))
    if not 0 <= value <= 232:
        raise ConfigError('--domain-id', 'domain_id', f'{value} is out of range', 'an integer 0..232')
    return value


def ros_arg_value(value: bool | int | float | str) -> str:
    """A ``-p name:=VALUE`` text that rcl types as ``value``'s own type, whatever its characters.

    rcl reads VALUE as YAML, so a string of digits would arrive as an integer (``12345``), ``12e4`` as a double,
    ``true`` as a bool; a string is therefore always given single-quoted (YAML: ``'`` doubled inside).
    """
    if isinstance(value, bool):
        return 'true' if value else 'false'
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        return repr(value)
    return "'" + str(value).replace("'", "''") + "'"


def node_ros_args(name: str, options: LaunchOptions,
                  overrides: dict[str, bool | int | float | str] | None = None) -> list[str]:
    """The ``--ros-args ...`` of one node: its name, the shipped and the user's params files, mode, sim time
    (both modes: the plant's /clock), seed and the launcher's overrides (typed values, see ros_arg_value)."""
    args = ['--ros-args', '-r', f'__node:={name}']
    ns = namespace(options)
    if ns:  # the graph's names are relative (topics.relative); the simulated clock moves with them
        args += ['-r', f'__ns:={ns}', '-r', f'{topics.CLOCK}:={ns}{topics.CLOCK}']
    shipped = default_params_file(name)
    if shipped.is_file():
        args += ['--params-file', str(shipped)]
    if options.params is not None:
        args += ['--params-file', str(options.params)]
    values: dict[str, bool | int | float | str] = {'mode': options.mode, 'use_sim_time': True}
    if options.seed is not None and name in (topics.LASER_SENSOR, topics.RIG_NODE):
        values['seed'] = int(options.seed)
    values.update(overrides or {})
    for key, value in values.items():
        args += ['-p', f'{key}:={ros_arg_value(value)}']
    return args


def _process_args(options: LaunchOptions) -> list[str]:
    # no log files under ~/.ros/log: a run writes nothing outside its bag / result file
    return ['--ros-args', *(['--log-level', options.log_level] if options.log_level else []),
            '--disable-external-lib-logs']


def node_argv(name: str, options: LaunchOptions,
              overrides: dict[str, bool | int | float | str] | None = None) -> list[str]:
    """The command line of one node process."""
    return [sys.executable, '-m', NODE_MODULES[name], *node_ros_args(name, options, overrides),
            *_process_args(options)[1:]]


def composed_argv(nodes: dict[str, dict[str, bool | int | float | str]], options: LaunchOptions) -> list[str]:
    """The command line of one process holding several nodes on one executor (``msbs_ros.nodes.compose``);
    ``nodes``: name -> the launcher's overrides for it."""
    import json

    spec = {name: node_ros_args(name, options, overrides) for name, overrides in nodes.items()}
    return [sys.executable, '-m', 'msbs_ros.nodes.compose', json.dumps(spec), *_process_args(options)]


def graph_env(options: LaunchOptions) -> dict[str, str]:
    return {
        'ROS_DOMAIN_ID': str(domain_id(options)),
        **partial.discovery_env(options.discovery, tuple(options.peers)),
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
        from msbs_ros.launch.params_file import check_params_file, check_params_values

        problems = check_params_file(options.params, declared_parameters())
        if not problems:
            problems = check_params_values(options.params, parameter_specs())
        if problems:
            # rclpy would silently ignore these keys; refuse before any node starts
            prefix = f'{options.params}: '
            raise ConfigError(str(options.params), '', '; '.join(p.removeprefix(prefix) for p in problems),
                              'only the parameters the nodes declare (see config/params/*.yaml)')
    if options.foxglove is not None or options.foxglove_host is not None:
        from msbs_ros.addresses import check_host

        port = options.foxglove
        if port is not None and (isinstance(port, bool) or not isinstance(port, int) or not 0 <= port <= 65535):
            raise ConfigError('--foxglove', 'foxglove', f'{port!r} is not a port', 'an integer 0..65535')
        if options.foxglove_host is not None:
            check_host(options.foxglove_host, allow_remote=True)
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
    namespace(options)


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
        live_view,
        plant,
        scene,
    )
    from msbs_ros.nodes.base import common_params

    common = list(common_params())
    return {
        topics.PLANT: common + list(plant.specs()),
        topics.LASER_SENSOR: common + list(laser_sensor.specs()),
        topics.CONTROLLER: common + list(controller.specs()),
        topics.AMPLIFIER: common + list(amplifier.specs()),
        topics.EXPERIMENT_DRIVER: common + list(experiment_driver.SPECS),
        topics.RIG_NODE: common + list(rig_node.specs()),
        topics.SCENE_NODE: common + list(scene.specs()),
        LIVE_VIEW: common + list(live_view.specs()),
    }


def declared_parameters() -> dict[str, list[str]]:
    """Node name -> the parameter names it declares (to check a user's params file before anything starts)."""
    return {node: [p.name for p in specs] for node, specs in parameter_specs().items()}


def device_port(options: LaunchOptions) -> int:
    """UDP port of the device on 127.0.0.1: one per domain id, so two runs never share a device."""
    return 47000 + 2 * domain_id(options)


def recorder_available() -> bool:
    return importlib.util.find_spec('msbs_ros.bag.recorder') is not None


class _Plan:
    """What one launch runs: the options resolved (rig, priority, experiment, run id, the nodes of this launch)
    and each node's parameter overrides."""

    def __init__(self, options: LaunchOptions) -> None:
        self.options = options
        self.rig = options.rig or DEFAULT_RIG[options.mode]
        self.priority = chain_priority(options)
        self.experiment = options.experiment
        if self.experiment is None and options.duration is not None:
            self.experiment = 'hold'
        self.run_id = options.run_id or secrets.token_hex(8)  # in the plant's ready: the driver trusts its own plant
        self.local = partial.ONLY_NAMES if options.only is None else options.only

    def chosen(self, *names: str) -> tuple[str, ...]:
        return tuple(n for n in names if n in self.local)

    def overrides_of(self, name: str) -> dict[str, bool | int | float | str]:
        options, priority, rig = self.options, self.priority, self.rig
        carries_run_id = name in (topics.PLANT, topics.AMPLIFIER, topics.RIG_NODE, topics.EXPERIMENT_DRIVER,
                                  topics.SCENE_NODE)
        out: dict[str, bool | int | float | str] = {'run_id': self.run_id} if carries_run_id else {}
        if name == topics.EXPERIMENT_DRIVER and topics.PLANT not in self.local and options.run_id is None:
            out['run_id'] = partial.ANY_PLANT  # its plant is on another launch, no shared --run-id: any plant
        if name in (topics.PLANT, topics.CONTROLLER, topics.RIG_NODE):
            out['wait_for_driver'] = self.experiment is not None
        if name in (topics.PLANT, topics.RIG_NODE) and options.rtf:
            out['rtf'] = float(options.rtf)
        if name in (topics.PLANT, topics.RIG_NODE) and options.force:
            out['force'] = True
        if name == topics.CONTROLLER and options.controller is not None:
            out['controller'] = options.controller
        if name in topics.CHAIN_NODES and priority:
            out['realtime_priority'] = int(priority)
            if not options.cpu_latency_hold:
                out['cpu_latency_hold'] = False
        elif name == topics.EXPERIMENT_DRIVER and priority:
            # at the chain's priority, as the recorder: below it, a chain that fills both cores starves the driver
            # until its pose batches' history wraps, and the run's result loses whole seconds
            out['realtime_priority'] = int(priority)
        if name == topics.RIG_NODE:
            out['implementation'] = rig
            # a managed node: the launch's lifecycle manager configures and activates it; a refusal ends it with its
            # own exit code (2 refused, 4 no device), which the launch reports
            out.update(autostart=False, exit_on_error=True)
            if rig == 'device':
                out['device_port'] = int(device_port(options))
                if options.device_host is not None:
                    out.update(device_host=options.device_host, device_remote=True)
        return out

    def rig_specs(self) -> list:
        """The rig's processes and the controller's, as the topology puts them."""
        from msbs_ros.launch.supervisor import ProcessSpec

        options, rig, chosen = self.options, self.rig, self.chosen
        specs = []
        rig_local = chosen(*partial.RIG_PARTS)
        if rig in ('emulated', 'device') and rig_local not in ((), partial.RIG_PARTS):
            raise ConfigError('--only', 'only', f'--rig {rig} is one rig node: it cannot run only '
                              f'{",".join(rig_local)}', 'all of plant, laser_sensor, amplifier (rig) or none of them')
        if rig == 'device' and rig_local and options.device_host is None:
            specs.append(ProcessSpec(DEVICE_EMULATOR, [sys.executable, '-m', 'msbs_ros.hardware.device_emulator',
                                                       '--port', str(device_port(options)),
                                                       *(['--seed', str(options.seed)] if options.seed is not None
                                                         else [])],
                                     priority_env(self.priority)))
        if rig == 'nodes':
            for name in chosen(*GRAPH_NODES):
                specs.append(ProcessSpec(name, node_argv(name, options, self.overrides_of(name))))
        elif rig in ('composed', 'single'):
            rig_nodes = chosen(topics.PLANT, topics.LASER_SENSOR, topics.AMPLIFIER)
            if rig == 'single':
                rig_nodes = chosen(topics.CONTROLLER, *rig_nodes)
            if rig_nodes:
                specs.append(ProcessSpec(RIG_PROCESS, composed_argv({n: self.overrides_of(n) for n in rig_nodes},
                                                                    options)))
            if rig == 'composed' and chosen(topics.CONTROLLER):
                specs.append(ProcessSpec(topics.CONTROLLER, node_argv(topics.CONTROLLER, options,
                                                                      self.overrides_of(topics.CONTROLLER))))
        else:
            for name in (topics.RIG_NODE, topics.CONTROLLER):
                if (name == topics.RIG_NODE and not rig_local) or (name == topics.CONTROLLER and not chosen(name)):
                    continue
                specs.append(ProcessSpec(name, node_argv(name, options, self.overrides_of(name))))
            if rig_local:
                ns = topics.absolute_namespace(options.namespace)
                specs.append(ProcessSpec(LIFECYCLE_MANAGER, [
                    sys.executable, '-m', 'msbs_ros.launch.lifecycle_manager', '--node', f'{ns}/{topics.RIG_NODE}',
                    '--timeout', f'{LIFECYCLE_TIMEOUT:g}', '--peers-of', ns + topics.CURRENT_COMMAND,
                    ns + topics.MEASURED_POSE, '--peers-wait', f'{PEERS_WAIT:g}', 'configure', 'activate'],
                    required=False))
        return specs

    def observer_specs(self) -> list:
        """The viewers (with the plant: on a partial launch, the rig's side) and the experiment driver."""
        from msbs_ros.launch.supervisor import ProcessSpec

        options, chosen = self.options, self.chosen
        specs = []
        if (options.foxglove is not None or options.foxglove_host is not None) and chosen(topics.PLANT):
            port = 8765 if options.foxglove is None else options.foxglove
            live: dict[str, bool | int | float | str] = {'port': int(port)}
            if options.foxglove_host is not None:
                live.update(host=options.foxglove_host, allow_remote=True)
            specs.append(ProcessSpec(LIVE_VIEW, node_argv(LIVE_VIEW, options, live)))
        if options.scene and chosen(topics.PLANT):
            specs.append(ProcessSpec(topics.SCENE_NODE, node_argv(topics.SCENE_NODE, options,
                                                                  self.overrides_of(topics.SCENE_NODE))))
        if self.experiment is not None and chosen(topics.EXPERIMENT_DRIVER):
            overrides = {**self.overrides_of(topics.EXPERIMENT_DRIVER), 'experiment': self.experiment}
            if options.quiet:
                overrides['progress_period'] = 0.0
            if options.duration is not None:
                overrides['duration'] = float(options.duration)
            if options.result_file is not None:
                overrides['result_file'] = str(options.result_file)
            specs.append(ProcessSpec(topics.EXPERIMENT_DRIVER,
                                     node_argv(topics.EXPERIMENT_DRIVER, options, overrides)))
        return specs

    def recorder_spec(self):
        """``--record``: msbs bag record of the experiment's topics -o PATH, with file logging off
        (launch.record_process); log times in simulated time in lockstep, on the wall clock in realtime (where
        simulated time follows it).  None without ``--record`` or when another launch records."""
        from msbs_ros.launch.supervisor import ProcessSpec

        options = self.options
        if options.record is None or not self.chosen(partial.RECORDER):
            return None
        if not recorder_available():
            raise ConfigError('--record', 'record', 'the bag recorder (msbs_ros.bag.recorder) is not installed')
        argv = [sys.executable, '-m', 'msbs_ros.launch.record_process', str(options.record)]
        if options.mode == 'lockstep':
            argv.append('--use-sim-time')
        if self.experiment is not None:
            argv += ['--experiment', self.experiment]
        # an observer of a SCHED_FIFO chain keeps up only under SCHED_FIFO itself, at the chain's priority: below it
        # (half, as before) the recorder beside a 4-process chain on a slow day lagged 2.1-3.0 s (the killed
        # controller's currents below 1 mA that late in the bag) and its socket overflowed (200,000 datagrams dropped
        # in an 8 s hold, each a repair for the chain's reliable writers); at it, 0.11-0.18 s and none dropped
        return ProcessSpec('recorder', argv, priority_env(self.priority), observer=True)


def graph_processes(options: LaunchOptions):
    """ProcessSpec list: the rig (as ``options.rig`` says), the controller, the experiment driver if an experiment
    is run, the recorder if asked; and the experiment's name (None: run until stopped)."""
    check_options(options)
    partial.check_partial(options)
    plan = _Plan(options)
    only = options.only
    if only is not None and options.run_id is None and len(plan.chosen(topics.PLANT, topics.AMPLIFIER)) == 1:
        raise ConfigError('--run-id', 'run_id', 'the plant takes only the currents of its own run id, and the '
                          'plant and the amplifier are on different launches here', 'the same --run-id ID on both')
    specs = plan.rig_specs() + plan.observer_specs()
    recorder = plan.recorder_spec()
    if recorder is not None:
        # first, so it subscribes before the plant starts; stopped last, so it takes the others' last messages
        specs.insert(0, recorder)
    if only is not None:
        if not specs:
            raise ConfigError('--only', 'only', f'{",".join(sorted(only))} runs nothing here (no --experiment for the '
                              'driver, no --record for the recorder)', 'at least one node to run')
        specs.append(peer_watch_spec(options, only, until_done=plan.experiment is not None
                                     and topics.EXPERIMENT_DRIVER not in only))
    return specs, plan.experiment


def peer_watch_spec(options: LaunchOptions, only: frozenset[str], until_done: bool):
    """The peer watch of a partial launch (launch.peer_watch): required (its exit ends the launch) on the side
    that waits for the other side's driver, optional (a peer loss still ends it) beside the driver."""
    from msbs_ros.launch.supervisor import ProcessSpec

    argv = [sys.executable, '-m', 'msbs_ros.launch.peer_watch', '--timeout', repr(float(options.peer_timeout)),
            *(['--until-done'] if until_done else []), *([] if options.experiment or options.duration else
                                                            ['--no-driver']),
            *partial.watched_topics(only), *_process_args(options)]
    return ProcessSpec(partial.PEER_WATCH, argv, priority_env(chain_priority(options)), required=until_done)
