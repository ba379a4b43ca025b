"""Defaults of the nodes' ROS parameters, taken from the sim core's run configuration.

The in-process simulation (msbs_core.sim.simulation) and the ROS graph must be built from the same numbers, so
every node declares its parameters with defaults read from the same run configuration file (``config/sim.yaml``
unless ``$MSBS_SIM_CONFIG`` names another); a ROS params file or ``-p`` then overrides single values.
Until the core's configuration loader exists the fallback values below (the sim core's documented defaults) apply.
"""
from __future__ import annotations

from typing import Any

_FALLBACK: dict[str, dict[str, Any]] = {
    'amplifier': {'control_rate': 1000.0, 'delay': 0.001, 'tau': 0.001, 'limit': 20.0},
    'laser_sensor': {'rate': 1000.0, 'noise_std': [2e-6, 2e-6, 2e-6, 5.1e-5, 3.5e-5, 3.5e-5],
                     'resolution': [1e-6, 1e-6, 1e-6, 1.8e-5, 1.25e-5, 1.25e-5], 'latency': 0.001, 'seed': 0},
}


def component_defaults(component: str) -> dict[str, Any]:
    """Parameter defaults of one node ('plant', 'laser_sensor', 'controller', 'amplifier')."""
    return dict(_FALLBACK[component])
