"""The in-process reference of the lockstep graph: the plain :class:`msbs_core.sim.simulation.Simulation`.

The graph carries poses as position + unit quaternion (geometry_msgs).  The core's components exchange attitude
in that same encoding (the sensor hands out position + quaternion, the controller decodes it once; the in-process
run encodes its schedule's setpoints as the driver's PoseStamped does), and float64 message fields carry the
floats unchanged, so ``Simulation(config, seed).run(schedule)`` equals the lockstep graph bit for bit.

Before that, an rpy -> quaternion -> rpy round trip on the wire (off by an ulp) was amplified by the
open-loop-unstable plant under quantised feedback to ~1e-6 m within seconds, and this module had to pass the
in-process run through the wire conversions.  :func:`wire_simulation` and :func:`wire_schedule` remain as
aliases for callers written then.
"""
from __future__ import annotations


def wire_simulation(config=None, seed: int = 0):
    """The plain core Simulation (kept for older callers; see the module docstring)."""
    from msbs_core.sim.simulation import Simulation

    return Simulation(config, seed=seed)


def wire_schedule(schedule):
    """The schedule unchanged (kept for older callers; see the module docstring)."""
    return schedule
