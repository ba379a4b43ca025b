"""The launcher's recorder process: ``msbs bag record`` of the experiment's topics, with file logging off.

``python -m msbs_ros.launch.record_process OUTPUT [--use-sim-time] [--experiment NAME] [--all]``: the recorder
of ``msbs bag record --topics ... -o OUTPUT`` (msbs_ros.bag.recorder), started with ``--ros-args
--disable-external-lib-logs`` so a launch writes no log file under ~/.ros/log.  What it records is what the run's
analysis and the shipped Foxglove layout read, through the observer streams, so that recording costs the 1 kHz
chain nothing per period (a reader of a chain topic is a second reader per period and per publisher):

- every experiment: the true pose of every period ten at a time (the pose batch, what ``msbs bag analyze/plot``
  read), the view streams (the scene, latched; the sampled true and measured pose, currents and wrench estimate at
  the chain nodes' ``sample_rate``: what the layout's panels show), the setpoints and the external wrench, /clock,
  the plant's events, /diagnostics and /rosout;
- ``drag`` also the measured pose and the two wrench topics at full rate (Fig. 15: the balance's estimate of every
  period);
- ``hold`` and a run without an experiment (the checkout and fault runs, whose every period is looked at): the whole
  interface table, the 1 kHz chain included, but the optional topics published only while subscribed (twist,
  wrench demand, wrench estimate: subscribing wakes their publishers);
- ``--all``: every topic and service (``-a``), the 1 kHz chain included.
"""
from __future__ import annotations

import sys
from pathlib import Path

from msbs_ros import frames, topics

#: published only while subscribed: recorded by the experiments that use them
OPTIONAL = (topics.TRUE_TWIST, topics.WRENCH_DEMAND, topics.WRENCH_ESTIMATE)
HEALTH = (topics.CLOCK, topics.PLANT_EVENTS, topics.DIAGNOSTICS, '/rosout')
#: what the shipped Foxglove layout shows: the scene, the streams' display-rate samples and the frames derived
#: from the sampled poses (msbs_ros.frames)
VIEWS = (topics.SCENE, *(topics.sampled(t) for t in (topics.TRUE_POSE, topics.MEASURED_POSE, topics.COIL_CURRENTS,
                                                      topics.WRENCH_ESTIMATE)), frames.TF)
#: what the analysis reads (msbs_ros.bag.analyze): the true pose of every period, batched, and the schedules
ANALYSED = (topics.POSE_BATCH, topics.SETPOINT, topics.EXTERNAL_WRENCH)
#: per experiment, what its analysis needs beyond that at full rate
FULL_RATE = {'drag': (topics.MEASURED_POSE, topics.WRENCH_DEMAND, topics.WRENCH_ESTIMATE)}


def default_topics(experiment: str | None) -> list[str]:
    """The topics the launcher records for ``experiment`` (None: no experiment)."""
    if experiment in ('step', 'drag'):
        return [*ANALYSED, *FULL_RATE.get(experiment, ()), *VIEWS, *HEALTH]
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
