"""``msbs run <node> [--ros-args ...]`` and ``msbs launch [...]`` (the ros2 run / ros2 launch of this project)."""
from __future__ import annotations

import argparse
import importlib
import sys
import tempfile
from pathlib import Path

from msbs_core.cli import args as cli_args

from msbs_ros.launch.graph import DEFAULT_RIG, EXPERIMENTS, NODE_MODULES, RIGS, LaunchOptions

__all__ = ['register']


def _run(args: argparse.Namespace) -> int:
    rest = list(args.node_args)
    if rest and rest[0] == '--':
        rest = rest[1:]
    _check_run_params(args.node, rest)
    module = importlib.import_module(NODE_MODULES[args.node])
    return int(module.main([f'msbs run {args.node}', *rest]) or 0)


def _check_run_params(node: str, ros_args: list[str]) -> None:
    """`msbs run`: each ``--params-file`` after ``--ros-args`` checked as the launcher checks ``--params`` (for the
    node's remapped name and namespace), so a file the node would refuse stops here in one line, not in rclpy."""
    from msbs_core.errors import ConfigError

    from msbs_ros.launch.graph import declared_parameters, parameter_specs
    from msbs_ros.launch.params_file import check_params_args, check_params_file, check_params_values

    files, pairs, name, namespace, ros = [], [], node, '', False
    for i, arg in enumerate(ros_args):
        if arg == '--ros-args':
            ros = True
        elif arg == '--':
            ros = False
        elif ros and arg == '--params-file' and i + 1 < len(ros_args):
            files.append(ros_args[i + 1])
        elif ros and arg in ('-p', '--param') and i + 1 < len(ros_args):
            pairs.append(ros_args[i + 1])
        elif ros and arg in ('-r', '--remap') and i + 1 < len(ros_args):
            key, _, value = ros_args[i + 1].partition(':=')
            if key == '__node':
                name = value
            elif key == '__ns':
                namespace = value
    problems = check_params_args(pairs, parameter_specs()[node])
    if problems:
        raise ConfigError('--ros-args', '', '; '.join(problems), f'values {node} accepts')
    if not files:
        return
    declared = {n: names for n, names in declared_parameters().items() if n != node}
    declared[name] = declared_parameters()[node]
    for file in files:
        if not Path(file).is_file():
            raise ConfigError(file, '', 'parameter file not found', 'a ROS parameter YAML file')
        problems = check_params_file(file, declared, namespace) or check_params_values(
            file, {name: parameter_specs()[node]}, namespace)
        if problems:
            raise ConfigError(file, '', '; '.join(p.removeprefix(f'{file}: ') for p in problems),
                              f'only the parameters {node} declares, with values it accepts')


def _launch(args: argparse.Namespace) -> int:

    from msbs_ros.launch.graph import graph_env, graph_processes
    from msbs_ros.launch.supervisor import Supervisor

    record = None
    if args.record is not None:
        record = Path(args.record) if args.record else _default_bag()
    with tempfile.TemporaryDirectory(prefix='msbs_launch_') as tmp:
        options = LaunchOptions(mode=args.mode, experiment=args.experiment, duration=args.duration,
                                params=Path(args.params) if args.params else None, domain_id=args.domain_id,
                                seed=args.seed, record=record, log_level=args.log_level,
                                controller=args.controller, rig=args.rig, rtf=args.rtf,
                                realtime_priority=args.realtime_priority, cpu_latency_hold=not args.no_cpu_latency_hold,
                                force=args.force, quiet=args.quiet,
                                scene=not args.no_scene,
                                foxglove=args.foxglove, foxglove_host=args.foxglove_host, namespace=args.namespace,
                                result_file=Path(args.result) if args.result else Path(tmp) / 'result.npz')
        _partial_options(options, args)
        specs, experiment = graph_processes(options)
        supervisor = Supervisor(specs, env={**_environ(), **graph_env(options)}, grace=args.grace,
                                linger=args.linger)
        rig = options.rig or DEFAULT_RIG[options.mode]
        supervisor.print(f'[launch] mode {options.mode}'
                         + (f' (paced at {options.rtf:g}x)' if options.rtf else '')
                         + f', domain id {graph_env(options)["ROS_DOMAIN_ID"]}, '
                         f'experiment {experiment or "none (Ctrl-C to stop)"}'
                         + f', rig {rig}, controller {options.controller or "from params (default pd)"}'
                         + (f', namespace {options.namespace}' if options.namespace else '')
                         + (f', recording to {record}' if record else ''))
        from msbs_ros.launch.graph import params_dir
        supervisor.print(f'[launch] shipped parameters from {params_dir()}')
        until = _announce_partial(supervisor, options, specs, experiment)
        outcome = supervisor.run(until=until)
        return _outcome(outcome, supervisor, options)


def _outcome(outcome, supervisor, options) -> int:
    """The launch's exit code and its last words (see the README's exit codes)."""
    from msbs_core.sim.report import format_result, load_result

    from msbs_ros.launch.peer_watch import EXIT_PEER_LOST
    from msbs_ros.process import EXIT_MODEL_LOST, EXIT_REFUSED, EXIT_STALL, EXIT_START

    if outcome.reason == 'died':
        said = supervisor.last_error(outcome.node)
        if outcome.node_code == EXIT_PEER_LOST:
            print(f'msbs launch: {said or "peer lost"}', file=sys.stderr)
            return EXIT_PEER_LOST
        if outcome.node_code == EXIT_STALL:
            print(f'msbs launch: {said or "stall"}', file=sys.stderr)
            return EXIT_STALL
        if outcome.node_code == EXIT_START:
            print(f'msbs launch: did not start: {outcome.node}: {said or "no first period"}', file=sys.stderr)
            return EXIT_START
        if outcome.node_code == EXIT_REFUSED:
            print(f'msbs launch: error: {outcome.node}: {said or "refused to start"}', file=sys.stderr)
            return EXIT_REFUSED
        print(f'msbs launch: node {outcome.node} died (exit code {outcome.node_code})'
              + (f': {said}' if said else ''), file=sys.stderr)
        return 1
    if outcome.reason == 'done' and options.result_file.is_file():
        result = load_result(options.result_file)
        print(format_result(result))
        print(supervisor.cpu.report(len(result.get('t', []))))
        if str(result.get('touchdown', '')) or str(result.get('lost', '')):
            return EXIT_MODEL_LOST
    if outcome.reason == 'done' and outcome.node == 'peer_watch':
        print('msbs launch: the other side\'s experiment driver ended the run cleanly')
    return outcome.code


def _partial_options(options, args) -> None:
    """--only, --run-id, --peer-timeout, --discovery, --peer onto the LaunchOptions (launch.partial)."""
    from msbs_ros.launch.partial import parse_only

    options.only = parse_only(args.only)
    options.run_id = args.run_id
    options.peer_timeout = args.peer_timeout
    options.discovery = args.discovery
    options.peers = tuple(args.peer or ())
    options.device_host = args.device_host


def _announce_partial(supervisor, options, specs, experiment) -> str | None:
    """Print the discovery range (and the run id of a partial launch); the process whose clean exit ends it."""
    from msbs_ros.launch.graph import graph_env

    env = graph_env(options)
    supervisor.print(f'[launch] discovery range {env["ROS_AUTOMATIC_DISCOVERY_RANGE"]}'
                     + (f', static peers {env["ROS_STATIC_PEERS"]}' if env.get('ROS_STATIC_PEERS') else ''))
    if options.only is None:
        return 'experiment_driver' if experiment else None
    import re

    found = re.search(r"run_id:='?([A-Za-z0-9_-]+)", ' '.join(a for spec in specs for a in spec.argv))
    run_id = found.group(1) if found else None
    supervisor.print(f'[launch] partial launch: {", ".join(s.name for s in specs)}'
                     + (f'; run id {run_id}' if run_id and run_id != 'any' else ''))
    if not experiment:
        return None
    return 'experiment_driver' if 'experiment_driver' in options.only else 'peer_watch'


def _rtf(text: str) -> float:
    import math

    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f'{text!r} is not a number') from None
    if not math.isfinite(value) or value < 0:
        raise argparse.ArgumentTypeError(f'{text!r}: expected a finite number >= 0')
    return value


def _environ() -> dict[str, str]:
    import os
    return dict(os.environ)


def _default_bag() -> Path:
    try:
        from msbs_ros.bag.recorder import default_output
        return Path(default_output())
    except ImportError:
        import time
        return Path('bags') / time.strftime('rosbag2_%Y_%m_%d-%H_%M_%S')


def _launch_run_options(p) -> None:
    g = p.add_argument_group('what runs')
    g.add_argument('--mode', choices=('realtime', 'lockstep'), default='lockstep', help='lockstep (default): each '
                   'period waits for its currents, bit for bit the in-process run; realtime: 1 kHz on the wall clock, '
                   'late currents are deadline misses')
    g.add_argument('--experiment', choices=EXPERIMENTS, default=None,
                   help='experiment to play (default: none, run until Ctrl-C)')
    g.add_argument('--duration', type=cli_args.duration, default=None, metavar='S',
                   help='run length in seconds (simulated in lockstep), at most 3600; default: the experiment\'s own')
    g.add_argument('--params', metavar='FILE', help='ROS parameter file (node: ros__parameters: ...), applied '
                   'after the shipped config/params/<node>.yaml')
    g.add_argument('--seed', type=cli_args.seed, default=None, help='random seed of the sensor noise, 0..2**31-1 '
                   '(default: params file)')
    g.add_argument('--controller', default=None, metavar='PLUGIN', help='controller plugin by name (entry-point '
                   'group msbs.controllers: pd, lqr, ...); default: the params file, else pd')
    g.add_argument('--log-level', type=cli_args.log_level, default=None,
                   help='rclpy log level of every node (debug, info, warn, error, fatal)')
    g.add_argument('--quiet', action='store_true', help='no progress lines while the run goes (the experiment '
                   'driver logs simulated time and real-time factor every 5 s by default: its progress_period)')


def _launch_rig_options(p) -> None:
    g = p.add_argument_group('the rig and its timing')
    g.add_argument('--rig', choices=RIGS, default=None, help='what stands behind the controller\'s topics: nodes '
                   '(plant, laser_sensor, amplifier processes; lockstep default), composed (the same nodes in one '
                   'process; realtime default), single (those and the controller in one process), emulated (one rig '
                   'node, hardware lifecycle), device (the rig node talking UDP to a device process; the device '
                   'emulator here)')
    g.add_argument('--realtime-priority', type=cli_args.integer(0, 98), default=None, metavar='N',
                   help='SCHED_FIFO priority of the '
                   'chain\'s processes (0: normal scheduling); default 10 in realtime (what a rig\'s control computer '
                   'runs with; refused without CAP_SYS_NICE, then the nodes run on with a warning), 0 in lockstep')
    g.add_argument('--no-cpu-latency-hold', action='store_true', help='realtime: let idle CPUs sleep deeply (by '
                   'default the chain\'s nodes hold /dev/cpu_dma_latency at 0 us, as cyclictest does: faster, '
                   'warm wake-ups, idle CPUs poll)')
    g.add_argument('--force', action='store_true', help='realtime: run on even when the preflight (the run\'s first '
                   'second, judged) finds the chain\'s round trip p99 over the rig\'s budget (by default the launch '
                   'then stops at once with exit code 2 and the figures)')
    g.add_argument('--rtf', type=_rtf, default=0.0, metavar='R', help='lockstep: pace simulated time at R x the wall '
                   'clock (1: real time; 0: as fast as the graph can, the default)')


def _launch_output_options(p) -> None:
    g = p.add_argument_group('what the run leaves and shows')
    g.add_argument('--record', nargs='?', const='', default=None, metavar='PATH',
                   help='record the run to a bag (a new folder; default bags/rosbag2_<time>). step and drag: the '
                   'true pose of every period (batched), the setpoints and external wrench, the scene and the '
                   'display-rate samples of the poses, currents and wrench estimate (what the shipped Foxglove '
                   'layout shows), events, diagnostics and /clock, no 1 kHz chain topic (drag adds its full-rate '
                   'measured pose and wrench topics); hold and no experiment: every topic of the interface table')
    g.add_argument('--result', metavar='FILE.npz', help='keep the experiment\'s trajectory and RMSEs in this file '
                   '(numpy .npz; see msbs_core.sim.report)')
    g.add_argument('--no-scene', action='store_true', help='do not start the scene node (the rig as '
                   'visualization_msgs/MarkerArray on /msbs/scene for RViz and Foxglove)')
    g.add_argument('--foxglove', nargs='?', type=cli_args.integer(0, 65535), const=8765, default=None,
                   metavar='PORT', help='serve the run live to Foxglove (WebSocket on 127.0.0.1:PORT, default 8765; '
                   'open config/foxglove/msbs.json as the layout)')
    g.add_argument('--foxglove-host', default=None, metavar='ADDRESS', help='bind the live view to this address '
                   'instead of 127.0.0.1 (anyone who can reach it sees the run: see the README\'s security notes)')


def _launch_graph_options(p) -> None:
    g = p.add_argument_group('the graph and its processes')
    g.add_argument('--domain-id', type=cli_args.integer(0, 232), default=None, metavar='N',
                   help='ROS_DOMAIN_ID (default: $ROS_DOMAIN_ID '
                   'or 0)')
    g.add_argument('--namespace', default=None, metavar='NS', help='ROS namespace of every node (topics, services '
                   'and /clock move into it; /diagnostics and /rosout stay global), so a second rig can run in the '
                   'same domain')
    g.add_argument('--linger', type=cli_args.number(0.0, 60.0, 's'), default=1.5, metavar='S',
                   help='after a node dies, keep the others '
                   'running this long (safety reaction, recording) before stopping them; exit code 1 either way')
    g.add_argument('--grace', type=cli_args.number(0.0, 60.0, 's'), default=5.0,
                   help='seconds each stop signal waits before the next')


def _launch_partial_options(p) -> None:
    g = p.add_argument_group('a partial launch (one side of a rig split over two launches or hosts)')
    g.add_argument('--only', default=None, metavar='NAMES', help='run only these nodes (comma list of plant, '
                   'laser_sensor, amplifier, controller, experiment_driver, recorder; rig = plant,laser_sensor,'
                   'amplifier); the others run on another launch in the same domain, e.g. on another host')
    g.add_argument('--run-id', default=None, metavar='ID', help='the run id the plant announces and the driver '
                   'trusts; give the same on both sides of a partial launch (default: a fresh one; a driver without '
                   'its plant then trusts the one plant on the domain)')
    g.add_argument('--peer-timeout', type=cli_args.number(0.1, 3600.0, 's'), default=5.0, metavar='S',
                   help='partial launch: end with exit code 6 when a topic from the other side is silent this long '
                   'after the run started (default 5)')
    g.add_argument('--discovery', choices=('localhost', 'subnet'), default='localhost',
                   help='ROS_AUTOMATIC_DISCOVERY_RANGE: localhost (default: this host only) or subnet (multicast '
                   'discovery on the local network; see the README\'s security notes)')
    g.add_argument('--peer', action='append', default=None, metavar='ADDRESS',
                   help='ROS_STATIC_PEERS: also discover the host at ADDRESS (repeatable; unicast, any range)')
    g.add_argument('--device-host', default=None, metavar='ADDRESS', help='--rig device: the device is at this IP '
                   'address, possibly on another host (then no device emulator starts here; start one there with '
                   'python -m msbs_ros.hardware.device_emulator --host ADDRESS --allow-remote --port P); default: '
                   'the emulator on 127.0.0.1')


def register(subparsers) -> None:
    p = subparsers.add_parser('run', help='run one node of the graph (like ros2 run msbs_ros <node>)',
                              description='Run one node; everything after the node name goes to rclpy, e.g. '
                              '--ros-args --params-file F -p key:=value -r __node:=name --log-level debug.')
    p.add_argument('node', choices=sorted(NODE_MODULES))
    p.add_argument('node_args', nargs=argparse.REMAINDER, help='--ros-args ... (passed to rclpy.init)')
    p.set_defaults(func=_run)

    p = subparsers.add_parser('launch', help='launch the emulated rig (plant, laser sensor, controller, amplifier)',
                              description='Start the graph as separate processes; with --experiment, play it and '
                              'exit 0 when done, printing the RMSE table beside the paper\'s.')
    _launch_run_options(p)
    _launch_rig_options(p)
    _launch_output_options(p)
    _launch_graph_options(p)
    _launch_partial_options(p)
    p.set_defaults(func=_launch)
