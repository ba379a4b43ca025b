"""``msbs bag``: record, info, play, export, analyze, plot, reindex (the ``ros2 bag`` verbs, without rosbag2)."""
from __future__ import annotations

import argparse
from pathlib import Path

from msbs_core.cli import Subcommands

from msbs_ros.bag_scene import add_scene_options

__all__ = ['register']


def _record(args: argparse.Namespace) -> int:
    from msbs_ros.bag.recorder import RecordOptions, TopicFilter, default_output, record

    topics = [*(args.topics_positional or ()), *(args.topics or ())]
    opts = RecordOptions(
        output=Path(args.output) if args.output else default_output(),
        topic_filter=TopicFilter(args.all, topics, args.regex, args.exclude_regex, args.include_hidden_topics),
        storage=args.storage, max_bag_duration=args.max_bag_duration, max_bag_size=args.max_bag_size,
        use_sim_time=args.use_sim_time, polling_interval=args.polling_interval / 1000.0,
        no_discovery=args.no_discovery, node_name=args.node_name)
    return record(opts)


def _info(args: argparse.Namespace) -> int:
    from msbs_ros.bag.info import format_info, read_bag_info

    print(format_info(read_bag_info(Path(args.path))), end='')
    return 0


def _play(args: argparse.Namespace) -> int:
    from msbs_ros.bag.player import PlayOptions, play

    return play(PlayOptions(Path(args.path), rate=args.rate, topics=args.topics or (), loop=args.loop,
                            clock_hz=args.clock, start_offset=args.start_offset, delay=args.delay))


def _export(args: argparse.Namespace) -> int:
    from msbs_ros.bag.export import export_csv

    out = export_csv(Path(args.path), Path(args.output) if args.output else None, args.topics or ())
    for path in out:
        print(path)
    return 0


def _reindex(args: argparse.Namespace) -> int:
    from msbs_ros.bag.reindex import reindex

    report = reindex(Path(args.path))
    print(report)
    return 0


def _analyze(args: argparse.Namespace) -> int:
    from msbs_ros.bag.analyze import analyze_bag, format_table

    print(format_table(analyze_bag(Path(args.path))))
    return 0


def _plot(args: argparse.Namespace) -> int:
    from msbs_ros.bag.analyze import plot_bag

    for path in plot_bag(Path(args.path), Path(args.output) if args.output else None):
        print(path)
    return 0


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


def register(subparsers: Subcommands) -> None:
    """Add ``msbs bag`` and its verbs to the ``msbs`` command."""
    bag = subparsers.add_parser('bag', help='record, inspect, play back and analyse rosbag2 bags',
                                description='ros2 bag verbs on top of the pure-Python rosbags library.')
    verbs = bag.add_subparsers(dest='verb', metavar='VERB', required=True)

    p = verbs.add_parser('record', help='record topics into a new bag (like ros2 bag record)')
    p.add_argument('topics_positional', nargs='*', metavar='TOPIC', help='topics to record')
    p.add_argument('-a', '--all', action='store_true', help='record all topics (hidden ones need '
                   '--include-hidden-topics)')
    p.add_argument('-t', '--topics', nargs='+', metavar='TOPIC', help='topics to record')
    p.add_argument('-e', '--regex', help='record topics matching this regular expression (re.search)')
    p.add_argument('-x', '--exclude-regex', help='do not record topics matching this regular expression')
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
    p.set_defaults(func=_record)

    p = verbs.add_parser('info', help='print bag information from metadata.yaml (like ros2 bag info)')
    p.add_argument('path')
    p.set_defaults(func=_info)

    p = verbs.add_parser('play', help='republish a bag with its original timing (like ros2 bag play)')
    p.add_argument('path')
    p.add_argument('-r', '--rate', type=_positive, default=1.0, help='playback speed factor (default 1)')
    p.add_argument('--topics', nargs='+', metavar='TOPIC', help='only these topics')
    p.add_argument('-l', '--loop', action='store_true', help='play again and again until interrupted')
    p.add_argument('--clock', type=_positive, nargs='?', const=40.0, default=None, metavar='HZ',
                   help='publish /clock from the bag time (default 40 Hz)')
    p.add_argument('--start-offset', type=_non_negative, default=0.0, metavar='SEC',
                   help='start this many seconds into the bag')
    p.add_argument('--delay', type=_non_negative, default=0.0, metavar='SEC',
                   help='wait this long after creating the publishers (discovery) before playing')
    p.set_defaults(func=_play)

    p = verbs.add_parser('export', help='export topics to one CSV table per topic')
    p.add_argument('path')
    p.add_argument('--topics', nargs='+', metavar='TOPIC', help='only these topics (default all)')
    p.add_argument('--format', choices=('csv',), default='csv')
    p.add_argument('-o', '--output', help='folder for the tables (default <bag>_csv next to the bag)')
    p.set_defaults(func=_export)

    p = verbs.add_parser('reindex', help='rebuild metadata.yaml and the MCAP index of a bag whose recorder died')
    p.add_argument('path')
    p.set_defaults(func=_reindex)

    p = verbs.add_parser('analyze', help='step-response RMSE table of a recorded run')
    p.add_argument('path')
    p.set_defaults(func=_analyze)

    p = verbs.add_parser('plot', help='Fig. 14 / Fig. 15 style plots of a recorded run')
    p.add_argument('path')
    p.add_argument('-o', '--output', help='folder for the figures (default <bag>_plots next to the bag)')
    p.set_defaults(func=_plot)
    add_scene_options(p)  # --scene [--at T]: msbs_ros.bag_scene
