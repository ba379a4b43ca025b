"""The experiment driver's verdict from its own record: a recorded pose outside the rig's operating range is a
lost model even when the plant's 'lost' event has not reached the driver before the run's last pose did."""
from __future__ import annotations

import numpy as np
from msbs_core.components.envelope import OperatingRange
from msbs_ros.nodes.experiment_driver import first_excursion

ENVELOPE = OperatingRange([0.0, 0.0, -0.04, 0.0, 0.0, 0.0], [0.03, 0.03, 0.03, 0.5236, 0.5236, 0.5236])


def test_a_record_inside_the_range_is_held():
    t = np.arange(5) * 1e-3
    pose = np.tile([0.0, 0.0, -0.04, 0.0, 0.0, 0.0], (5, 1)) + 1e-3
    assert first_excursion(ENVELOPE, t, pose) == ''
    assert first_excursion(ENVELOPE, t[:0], pose[:0]) == ''


def test_the_first_pose_outside_is_named_with_its_time():
    t = np.arange(5) * 1e-3
    pose = np.tile([0.0, 0.0, -0.04, 0.0, 0.0, 0.0], (5, 1))
    pose[3, 3] = np.pi  # turned over at period 3
    pose[4, 2] = 0.06  # and then out in z
    said = first_excursion(ENVELOPE, t, pose)
    assert said == 'roll = 180.0 deg, beyond 0.0 +- 30.0 deg (operating range) at t = 0.003 s'
    pose[1, 0] = np.nan  # a NaN pose counts as outside
    assert first_excursion(ENVELOPE, t, pose).endswith('at t = 0.001 s')
