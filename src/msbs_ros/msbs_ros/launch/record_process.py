"""The launcher's recorder process: ``msbs bag record -a`` with file logging off.

``python -m msbs_ros.launch.record_process OUTPUT [--use-sim-time]``: the same recorder as ``msbs bag record -a
-o OUTPUT`` (msbs_ros.bag.recorder), started with ``--ros-args --disable-external-lib-logs`` so a launch writes
no log file under ~/.ros/log: nothing outside the bag it was asked for.
"""
from __future__ import annotations

import sys
from pathlib import Path


def main(argv=None) -> int:
    from msbs_ros.bag.recorder import RecordOptions, TopicFilter, record
    from msbs_ros.launch.lifeline import tie_to_launcher

    tie_to_launcher()

    args = list(sys.argv[1:] if argv is None else argv)
    sim_time = '--use-sim-time' in args
    out = [a for a in args if a != '--use-sim-time']
    return record(RecordOptions(output=Path(out[0]), topic_filter=TopicFilter(all_topics=True),
                                use_sim_time=sim_time, ros_args=['--disable-external-lib-logs']))


if __name__ == '__main__':
    raise SystemExit(main())
