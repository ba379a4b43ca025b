"""The topic contract of the emulated rig: names, types, units, frames, rates and QoS.

This module is the single source of truth for the README's interface table and for the conformance tests;
the hardware side is held to it.  All values SI, frames REP 103 (frame ids below).  Nodes import the names
from here; nobody types a topic string twice.
"""
from __future__ import annotations

from dataclasses import dataclass

#: frame ids
RIG_FRAME = 'msbs_rig'  #: REP 103 rig frame: origin at the rig centre, x along the tunnel flow, z up
BODY_FRAME = 'msbs_model'  #: body frame of the suspended model: origin at its centre of mass, x along its axis

#: coil names in the order of Table 3's current rows dI0..dI7 (JointState.name carries them)
COIL_NAMES = tuple(f'coil{i}' for i in range(8))


@dataclass(frozen=True)
class Topic:
    name: str
    type: str  #: ROS interface type, pkg/msg/Name
    publisher: str  #: node that publishes it
    subscribers: tuple[str, ...]
    rate: str  #: nominal rate
    units: str
    qos: str  #: 'reliable' | 'sensor_data' | 'clock' | 'latched'
    description: str


CLOCK = '/clock'
TRUE_POSE = '/msbs/plant/pose'
TRUE_TWIST = '/msbs/plant/twist'
PLANT_EVENTS = '/msbs/plant/events'
EXTERNAL_WRENCH = '/msbs/plant/external_wrench'
MEASURED_POSE = '/msbs/sensor/pose'
SETPOINT = '/msbs/controller/setpoint'
CURRENT_COMMAND = '/msbs/controller/current_command'
WRENCH_DEMAND = '/msbs/controller/wrench_demand'
WRENCH_ESTIMATE = '/msbs/controller/wrench_estimate'
COIL_CURRENTS = '/msbs/amplifier/currents'
DIAGNOSTICS = '/diagnostics'
