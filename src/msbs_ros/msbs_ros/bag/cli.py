"""``msbs bag``: record, info, play, export, analyze, plot, reindex (the ``ros2 bag`` verbs, without rosbag2)."""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

from msbs_core.cli import args as cli_args

from msbs_ros.bag.errors import BagError
from msbs_ros.bag.scene import add_scene_options

__all__ = ['register']


def _warn(text: str) -> None:
    print(f'msbs bag: warning: {text}', file=sys.stderr, flush=True)


def _custom_data(pairs: list[str] | None) -> dict[str, str]:
    out = {}
    for pair in pairs or ():
        key, sep, value = pair.partition('=')
        if not sep or not key:
            raise BagError('--custom-data', f'{pair!r} is not KEY=VALUE')
        out[key] = value  # the last value wins, as rosbag2
    return out


def _record(args: argparse.Namespace) -> int:
    from msbs_ros.bag.recorder import RecordOptions, TopicFilter, default_output, record
    from msbs_ros.bag.storage import PRESETS

    topics = [*(args.topics_positional or ()), *(args.topics or ())]
    compression, chunk = PRESETS[args.storage_preset_profile or 'none']
    if args.compression_format:
        compression = args.compression_format
    if args.storage != 'mcap' and (args.compression_format or args.storage_preset_profile):
        raise BagError('--compression-format', 'chunk compression and presets need --storage mcap')
    opts = RecordOptions(
        output=Path(args.output) if args.output else default_output(),
        topic_filter=TopicFilter(args.all or args.all_topics, topics, args.regex, args.exclude_regex,
                                 args.include_hidden_topics, args.all or args.all_services, args.services or ()),
        storage=args.storage, max_bag_duration=args.max_bag_duration, max_bag_size=args.max_bag_size,
        use_sim_time=args.use_sim_time, polling_interval=args.polling_interval / 1000.0,
        no_discovery=args.no_discovery, node_name=args.node_name, compression=compression, chunk_size=chunk,
        start_paused=args.start_paused, custom_data=_custom_data(args.custom_data))
    return record(opts)


def _info(args: argparse.Namespace) -> int:
    from msbs_ros.bag.info import format_info, read_bag_info

    print(format_info(read_bag_info(Path(args.path), allow_damaged=args.allow_damaged)), end='')
    return 0


def _play(args: argparse.Namespace) -> int:
    from msbs_ros.bag.player import PlayOptions, play

    return play(PlayOptions(Path(args.path), rate=args.rate, topics=args.topics or (), loop=args.loop,
                            clock_hz=args.clock, start_offset=args.start_offset, delay=args.delay,
                            start_paused=args.start_paused, node_name=args.node_name,
                            allow_damaged=args.allow_damaged))


def _export(args: argparse.Namespace) -> int:
    from msbs_ros.bag.export import export_csv

    out = export_csv(Path(args.path), Path(args.output) if args.output else None, args.topics or (),
                     allow_damaged=args.allow_damaged, warn=_warn)
    for path in out:
        print(path)
    return 0


def _reindex(args: argparse.Namespace) -> int:
    from msbs_ros.bag.reindex import reindex

    report = reindex(Path(args.path))
    print(report)
    return 0


NAMESPACE_HELP = "the run's msbs launch --namespace (its topics under /NS/msbs/...; default: the root graph)"


def _analyze(args: argparse.Namespace) -> int:
    from msbs_ros.bag.analyze import analyze_bag, bag_epochs, format_table

    path, options = Path(args.path), {'allow_damaged': args.allow_damaged, 'warn': _warn, 'namespace': args.namespace}
    n = bag_epochs(path, **options)
    if n <= 1:
        print(format_table(analyze_bag(path, **options)))
        return 0
    for epoch in range(n):  # a bag with resets: each run from t = 0 on its own
        print(('' if epoch == 0 else '\n') + (f'epoch {epoch} (after reset {epoch})' if epoch else
                                                 'epoch 0 (before the first reset)'))
        print(format_table(analyze_bag(path, **options, epoch=epoch)))
    return 0


def _plot(args: argparse.Namespace) -> int:
    from msbs_ros.bag.analyze import plot_bag

    for path in plot_bag(Path(args.path), Path(args.output) if args.output else None,
                         allow_damaged=args.allow_damaged, warn=_warn, namespace=args.namespace):
        print(path)
    return 0


def _ctl(args: argparse.Namespace) -> int:
    from msbs_ros.bag.control import run_verb

    return run_verb(args.node, args.action, args.value, args.timeout, args.domain_id)


def _positive(text: str) -> float:
    value = float(text)
    if not value > 0:
        raise argparse.ArgumentTypeError(f'{text} is not > 0')
    return value


def _non_negative(text: str) -> float:
    value = float(text)
    if value < 0:
        raise argparse.ArgumentTypeError(f'{text} is < 0')
    return value


def _add_record(verbs) -> None:
    """``msbs bag record``: ros2 bag record's options."""
    p = verbs.add_parser('record', help='record topics into a new bag (like ros2 bag record)')
    p.add_argument('topics_positional', nargs='*', metavar='TOPIC', help='topics to record')
    p.add_argument('-a', '--all', action='store_true', help='record all topics and services (hidden topics need '
                   '--include-hidden-topics)')
    p.add_argument('--all-topics', action='store_true', help='record all topics, no services')
    p.add_argument('--all-services', action='store_true', help='record all services (their service event '
                   'topics, published where service introspection is on)')
    p.add_argument('-t', '--topics', nargs='+', metavar='TOPIC', help='topics to record')
    p.add_argument('--services', nargs='+', metavar='SERVICE', help='services to record')
    p.add_argument('-e', '--regex', help='record topics and services matching this regular expression (re.search)')
    p.add_argument('-x', '--exclude-regex', help='do not record topics or services matching this regular '
                   'expression')
    p.add_argument('--include-hidden-topics', action='store_true')
    p.add_argument('-o', '--output', help='bag folder to create (default bags/rosbag2_YYYY_MM_DD-HH_MM_SS); '
                   'never overwritten')
    p.add_argument('-s', '--storage', choices=('mcap', 'sqlite3'), default='mcap', help='storage (default mcap)')
    p.add_argument('-d', '--max-bag-duration', type=_non_negative, default=0.0, metavar='SEC',
                   help='start a new file after this many seconds (0: never)')
    p.add_argument('-b', '--max-bag-size', type=int, default=0, metavar='BYTES',
                   help='start a new file when the current one exceeds this size (0: never)')
    p.add_argument('--use-sim-time', action='store_true', help='stamp messages with /clock time')
    p.add_argument('-p', '--polling-interval', type=_positive, default=100.0, metavar='MS',
                   help='graph polling period for new topics (default 100 ms)')
    p.add_argument('--no-discovery', action='store_true', help='only subscribe to topics present at start')
    p.add_argument('--node-name', default='msbs_bag_recorder')
    p.add_argument('--start-paused', action='store_true', help='start paused (resume with `msbs bag ctl NODE '
                   'resume`)')
    p.add_argument('--storage-preset-profile', choices=('none', 'fastwrite', 'zstd_fast', 'zstd_small'),
                   help='MCAP preset as rosbag2\'s (zstd_*: zstd-compressed chunks)')
    p.add_argument('--compression-format', choices=('zstd', 'lz4'), help='compress each MCAP chunk (readable '
                   'by every MCAP reader; rosbag2\'s file/message compression modes are not offered)')
    p.add_argument('--custom-data', nargs='*', metavar='KEY=VALUE', help='store in metadata.yaml custom_data')
    p.set_defaults(func=_record)


def _add_play(verbs, damaged_help: str) -> None:
    """``msbs bag play``: ros2 bag play's options."""
    p = verbs.add_parser('play', help='republish a bag with its original timing (like ros2 bag play)')
    p.add_argument('path')
    p.add_argument('-r', '--rate', type=_positive, default=1.0, help='playback speed factor (default 1)')
    p.add_argument('--topics', nargs='+', metavar='TOPIC', help='only these topics')
    p.add_argument('-l', '--loop', action='store_true', help='play again and again until interrupted')
    p.add_argument('--clock', type=_positive, nargs='?', const=40.0, default=None, metavar='HZ',
                   help='publish /clock from the bag time (default 40 Hz)')
    p.add_argument('--start-offset', type=_non_negative, default=0.0, metavar='SEC',
                   help='start this many seconds into the bag')
    p.add_argument('-d', '--delay', type=_non_negative, default=0.0, metavar='SEC',
                   help='sleep this long before playing, before every loop (as rosbag2)')
    p.add_argument('-p', '--start-paused', action='store_true', help='start paused (resume with `msbs bag ctl '
                   'NODE resume`, step with `play-next`)')
    p.add_argument('--node-name', default='msbs_bag_player')
    p.add_argument('--allow-damaged', action='store_true', help=damaged_help)
    p.set_defaults(func=_play)


def register(subparsers) -> None:
    """Add ``msbs bag`` and its verbs to the ``msbs`` command."""
    bag = subparsers.add_parser('bag', help='record, inspect, play back and analyse rosbag2 bags',
                                description='ros2 bag verbs on top of the pure-Python rosbags library.')
    verbs = bag.add_subparsers(dest='verb', metavar='VERB', required=True)

    _add_record(verbs)

    damaged_help = 'use the intact part of a bag with damaged chunks (each damage is reported)'
    p = verbs.add_parser('info', help='print bag information (like ros2 bag info); a bag folder or an .mcap file')
    p.add_argument('path')
    p.add_argument('--allow-damaged', action='store_true', help='describe a damaged bag and list its damage')
    p.set_defaults(func=_info)
    _add_play(verbs, damaged_help)

    p = verbs.add_parser('export', help='export topics to one CSV table per topic')
    p.add_argument('path')
    p.add_argument('--topics', nargs='+', metavar='TOPIC', help='only these topics (default all)')
    p.add_argument('--format', choices=('csv',), default='csv')
    p.add_argument('-o', '--output', help='folder for the tables (default <bag>_csv next to the bag)')
    p.add_argument('--allow-damaged', action='store_true', help=damaged_help)
    p.set_defaults(func=_export)

    p = verbs.add_parser('reindex', help='rebuild metadata.yaml and the MCAP index of a bag whose recorder died '
                         'or whose chunks are damaged (reports what could not be recovered)')
    p.add_argument('path')
    p.set_defaults(func=_reindex)

    p = verbs.add_parser('analyze', help='step-response RMSE table of a recorded run')
    p.add_argument('path')
    p.add_argument('--allow-damaged', action='store_true', help=damaged_help)
    p.add_argument('--namespace', default='', metavar='NS', help=NAMESPACE_HELP)
    p.set_defaults(func=_analyze)

    p = verbs.add_parser('plot', help='Fig. 14 / Fig. 15 style plots of a recorded run')
    p.add_argument('path')
    p.add_argument('-o', '--output', help='folder for the figures (default <bag>_plots next to the bag)')
    p.add_argument('--allow-damaged', action='store_true', help=damaged_help)
    p.add_argument('--namespace', default='', metavar='NS', help=NAMESPACE_HELP)
    p.set_defaults(func=_plot)
    add_scene_options(p)  # --scene [--at T]: msbs_ros.bag.scene

    from msbs_ros.bag.control import ACTIONS
    p = verbs.add_parser('ctl', help='control a running player or recorder through its services')
    p.add_argument('node', help='node name of the player or recorder (msbs_bag_player, msbs_bag_recorder)')
    p.add_argument('action', choices=sorted(ACTIONS), help='; '.join(f'{a}: {h}' for a, (_, h) in sorted(
        ACTIONS.items())))
    p.add_argument('value', nargs='?', type=float, help='set-rate: the new rate factor (> 0)')
    p.add_argument('--timeout', type=_positive, default=10.0, metavar='SEC',
                   help='wait this long for the service (default 10 s)')
    p.add_argument('--domain-id', type=cli_args.integer(0, 232), default=None, metavar='N',
                   help='ROS_DOMAIN_ID of the graph (default: $ROS_DOMAIN_ID or 0)')
    p.set_defaults(func=_ctl)
