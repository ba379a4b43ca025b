"""The launcher's recorder process: ``msbs bag record`` of the experiment's topics, with file logging off.

``python -m msbs_ros.launch.record_process OUTPUT [--use-sim-time] [--experiment NAME] [--all]``: the recorder
of ``msbs bag record --topics ... -o OUTPUT`` (msbs_ros.bag.recorder), started with ``--ros-args
--disable-external-lib-logs`` so a launch writes no log file under ~/.ros/log. By default it records the topics
of the interface table except the optional ones published only while subscribed (twist, wrench demand, wrench
estimate): subscribing wakes their publishers, which costs the graph a publish per period each; the drag
experiment records those too (Fig. 15 and the balance estimate need them). ``--all`` records every topic (``-a``).
"""
from __future__ import annotations

import sys
from pathlib import Path

from msbs_ros import topics

#: published only while subscribed: recorded for the experiments that use them
OPTIONAL = (topics.TRUE_TWIST, topics.WRENCH_DEMAND, topics.WRENCH_ESTIMATE)
USES_OPTIONAL = ('drag',)


def default_topics(experiment: str | None) -> list[str]:
    """The topics the launcher records for ``experiment`` (None: no experiment)."""
    names = [t.name for t in topics.TOPICS if experiment in USES_OPTIONAL or t.name not in OPTIONAL]
    return [*names, '/rosout']


def main(argv=None) -> int:
    import argparse

    from msbs_ros.launch.lifeline import take_priority, tie_to_launcher

    tie_to_launcher()
    take_priority()  # before rclpy starts its threads
    from msbs_ros.bag.recorder import RecordOptions, TopicFilter, record

    ap = argparse.ArgumentParser(prog='record_process')
    ap.add_argument('output')
    ap.add_argument('--use-sim-time', action='store_true')
    ap.add_argument('--experiment')
    ap.add_argument('--all', action='store_true')
    a = ap.parse_args(sys.argv[1:] if argv is None else argv)
    wanted = TopicFilter(all_topics=True, all_services=True) if a.all else \
        TopicFilter(topics=default_topics(a.experiment))
    return record(RecordOptions(output=Path(a.output), topic_filter=wanted, use_sim_time=a.use_sim_time,
                                ros_args=['--disable-external-lib-logs']))


if __name__ == '__main__':
    raise SystemExit(main())
