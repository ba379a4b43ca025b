"""The launcher's recorder process: ``msbs bag record`` of the experiment's topics, with file logging off.

``python -m msbs_ros.launch.record_process OUTPUT [--use-sim-time] [--experiment NAME] [--all]``: the recorder
of ``msbs bag record --topics ... -o OUTPUT`` (msbs_ros.bag.recorder), started with ``--ros-args
--disable-external-lib-logs`` so a launch writes no log file under ~/.ros/log. It records the experiment's
topics: for ``step``, what ``msbs bag analyze/plot`` read (true pose, setpoints, external wrench) plus /clock,
events, diagnostics and /rosout; for ``drag`` also the measured pose and the two wrench topics (Fig. 15, the
balance estimate); otherwise (``hold``, no experiment: the checkout runs) the whole interface table except the
optional topics published only while subscribed (twist, wrench demand, wrench estimate), since subscribing wakes
their publishers: a publish per period each. Every recorded 1 kHz topic costs the graph CPU (a second reader per
publisher, the recorder's share of 2 cores), so the step run records one of them (the true pose), not eight.
``--all`` records every topic and service (``-a``).
"""
from __future__ import annotations

import sys
from pathlib import Path

from msbs_ros import topics

#: published only while subscribed: recorded for the experiments that use them
OPTIONAL = (topics.TRUE_TWIST, topics.WRENCH_DEMAND, topics.WRENCH_ESTIMATE)
HEALTH = (topics.CLOCK, topics.PLANT_EVENTS, topics.DIAGNOSTICS, '/rosout')
#: what the analysis of each experiment reads (msbs_ros.bag.analyze)
ANALYSED = {
    'step': (topics.TRUE_POSE, topics.SETPOINT, topics.EXTERNAL_WRENCH),
    'drag': (topics.TRUE_POSE, topics.SETPOINT, topics.EXTERNAL_WRENCH, topics.MEASURED_POSE, topics.WRENCH_DEMAND,
             topics.WRENCH_ESTIMATE),
}


def default_topics(experiment: str | None) -> list[str]:
    """The topics the launcher records for ``experiment`` (None: no experiment)."""
    if experiment in ANALYSED:
        return [*ANALYSED[experiment], *HEALTH]
    return [*(t.name for t in topics.TOPICS if t.name not in OPTIONAL), '/rosout']


def main(argv=None) -> int:
    import argparse

    from msbs_ros.process import take_priority, tie_to_launcher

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
