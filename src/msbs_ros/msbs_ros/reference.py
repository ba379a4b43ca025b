"""The in-process reference the lockstep graph is compared with: msbs_core's Simulation, seen through the wire.

The graph carries poses as position + unit quaternion (geometry_msgs), so a measured pose or a setpoint reaches
the controller as ``rpy(quaternion(rpy))`` of the value the core computed: equal to within an ulp, not always
bit-equal.  That ulp matters: under quantised feedback a perturbation below the sensor's resolution sees no
feedback at all and grows with the open-loop unstable modes (~17-30 /s here) until it flips a quantisation step,
so two runs one ulp apart differ by ~1e-6 m after two seconds.  :func:`wire_simulation` therefore passes the
sensor output and the schedule's setpoints through the very conversions the nodes use; with it the graph and
the in-process run agree bit for bit (the integration test checks 1e-9 and reports the maximum difference).
"""
from __future__ import annotations

import numpy as np

from msbs_ros import conversions as cv


def wire_pose6(pose6) -> tuple[float, ...]:
    """What a pose6 becomes after the sensor node's message and the controller node's decoding."""
    msg = cv.measured_pose_msg(0, pose6, np.zeros(6))
    return tuple(cv.pose6_from_msg(msg).tolist())


def wire_setpoint(pose6) -> np.ndarray:
    """What a scheduled setpoint becomes after the driver's PoseStamped and the controller's decoding."""
    return cv.pose6_from_msg(cv.setpoint_msg(0, pose6))


class WireSensor:
    """A LaserSensor whose output goes through :func:`wire_pose6` (an adapter, same interface)."""

    def __init__(self, sensor) -> None:
        self._sensor = sensor

    def __getattr__(self, name):
        return getattr(self._sensor, name)

    def sample_tuple(self, t: float, pose: tuple[float, ...]):
        y = self._sensor.sample_tuple(t, pose)
        return None if y is None else wire_pose6(y)

    def sample(self, t: float, pose):
        y = self.sample_tuple(t, tuple(float(v) for v in np.asarray(pose, dtype=float).reshape(6)))
        return None if y is None else np.array(y)


def wire_simulation(config=None, seed: int = 0):
    """A Simulation whose sensor output passes through the wire conversions (see the module docstring)."""
    from msbs_core.sim.simulation import Simulation

    sim = Simulation(config, seed=seed)
    sim.sensor = WireSensor(sim.sensor)
    return sim


def wire_schedule(schedule):
    """A copy of a Schedule with its setpoints passed through the wire conversions."""
    from dataclasses import replace

    return replace(schedule, setpoints=[(t, wire_setpoint(p)) for t, p in schedule.setpoints],
                   wrenches=list(schedule.wrenches))
