"""Message conversions: exact round trips, frames, covariance, and rejection of bad messages."""
from __future__ import annotations

import math

import numpy as np
import pytest
from msbs_core.errors import InputError
from msbs_ros.topics import COIL_NAMES, RIG_FRAME

from msbs_ros import conversions as cv


def test_stamp_round_trip_is_exact():
    for ns in (0, 1, 999_999_999, 1_000_000_000, 123_456_789_012_345):
        assert cv.stamp_to_ns(cv.ns_to_stamp(ns)) == ns
    assert cv.seconds_to_ns(0.001 * 2000) == 2_000_000_000


def test_currents_round_trip_bit_exact_and_reorder():
    c = np.random.default_rng(1).normal(size=8) * 7.3
    msg = cv.currents_msg(5_000_000, c)
    assert list(msg.name) == list(COIL_NAMES)
    assert np.array_equal(cv.currents_from_msg(msg), c)
    msg.name = list(reversed(COIL_NAMES))
    msg.effort = list(reversed(c.tolist()))
    assert np.array_equal(cv.currents_from_msg(msg), c)


@pytest.mark.parametrize('effort,names', [
    ([1.0] * 7, list(COIL_NAMES[:7])),
    ([1.0] * 7 + [math.nan], list(COIL_NAMES)),
    ([1.0] * 8, [f'x{i}' for i in range(8)]),
])
def test_bad_currents_rejected(effort, names):
    msg = cv.currents_msg(0, np.zeros(8))
    msg.effort, msg.name = effort, names
    with pytest.raises(InputError, match='/topic'):
        cv.currents_from_msg(msg, '/topic')


def test_pose_round_trip_and_frame():
    pose6 = np.array([1e-3, -2e-3, -0.04, 0.01, -0.02, 0.03])
    msg = cv.setpoint_msg(7, pose6)
    assert msg.header.frame_id == RIG_FRAME
    back = cv.pose6_from_msg(msg)
    np.testing.assert_allclose(back, pose6, atol=1e-15)
    pos, q = cv.pose_from_msg(msg)
    assert np.array_equal(pos, pose6[:3])
    assert abs(np.linalg.norm(q) - 1) < 1e-15


def test_non_unit_quaternion_and_nan_position_rejected():
    msg = cv.setpoint_msg(0, np.zeros(6))
    msg.pose.orientation.w = 2.0
    with pytest.raises(InputError, match='unit quaternion'):
        cv.pose6_from_msg(msg, '/sp')
    msg = cv.setpoint_msg(0, np.zeros(6))
    msg.pose.position.x = math.inf
    with pytest.raises(InputError, match='non-finite'):
        cv.pose6_from_msg(msg, '/sp')


def test_measured_pose_covariance_is_noise_variance():
    std = np.array([1e-5, 2e-5, 3e-5, 1e-4, 2e-4, 3e-4])
    msg = cv.measured_pose_msg(3, np.zeros(6), std)
    cov = np.array(msg.pose.covariance).reshape(6, 6)
    assert np.array_equal(np.diag(cov), std ** 2)
    assert np.count_nonzero(cov - np.diag(np.diag(cov))) == 0
    np.testing.assert_allclose(cv.pose6_from_msg(msg), np.zeros(6), atol=0)


def test_wrench_round_trip():
    w = np.array([0.1, -0.2, 8.7, 1e-3, -2e-3, 3e-3])
    msg = cv.wrench_stamped(0, w)
    assert np.array_equal(cv.wrench_from_msg(msg), w)
    with pytest.raises(InputError):
        cv.wrench_stamped(0, w[:5])
