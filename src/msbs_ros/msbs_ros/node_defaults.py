"""The nodes' view of the run configuration: parameter defaults read from it, parameter values merged back in.

Every node declares its physical parameters with defaults from the same run configuration the in-process run
reads (the shipped ``config/sim.yaml``, or the file ``$MSBS_SIM_CONFIG`` names, merged over it), and builds its
component with the core's builder (:mod:`msbs_core.sim.builders`) from that configuration with its own parameter
values (``control_rate`` included) merged in as overrides.
"""
from __future__ import annotations

import os
from functools import lru_cache
from pathlib import Path
from typing import Any

from msbs_core.sim.builders import config_value
from msbs_core.sim.run_config import RunConfig, load_run_config

#: node parameter -> dotted key of the run configuration, per node
PARAM_KEYS: dict[str, dict[str, str]] = {
    'plant': {'substeps': 'plant.substeps', 'initial_pose': 'plant.initial_pose'},
    'laser_sensor': {'rate': 'sensor.rate', 'noise_std': 'sensor.noise_std', 'resolution': 'sensor.resolution',
                     'latency': 'sensor.latency'},
    'controller': {'bandwidth_hz': 'control.bandwidth_hz', 'damping': 'control.damping'},
    'amplifier': {'delay': 'amplifier.delay', 'tau': 'amplifier.tau', 'limit': 'amplifier.limit'},
}
#: parameters every node has that map to the run configuration
COMMON_KEYS = {'control_rate': 'control.rate'}


def config_file() -> str | None:
    """The user's run configuration file (``$MSBS_SIM_CONFIG``), or None for the shipped one alone."""
    return os.environ.get('MSBS_SIM_CONFIG') or None


def run_config(path: str | None = None) -> RunConfig:
    """The run configuration (``$MSBS_SIM_CONFIG`` over the shipped one when ``path`` is None), cached by the
    resolved file (a process that changes ``$MSBS_SIM_CONFIG`` gets the new file's)."""
    chosen = path or config_file()
    return _load(str(Path(chosen).resolve()) if chosen else None)


@lru_cache(maxsize=4)
def _load(path: str | None) -> RunConfig:
    return load_run_config(path)


def component_defaults(component: str) -> dict[str, Any]:
    """Parameter defaults of one node ('plant', 'laser_sensor', 'controller', 'amplifier')."""
    cfg = run_config()
    return {name: config_value(cfg, key) for name, key in {**PARAM_KEYS[component], **COMMON_KEYS}.items()}


def overrides(component: str, values: dict[str, Any]) -> dict:
    """Node parameter values -> a nested override dict for ``load_run_config`` (unknown names are ignored)."""
    nested: dict = {}
    for name, key in {**PARAM_KEYS.get(component, {}), **COMMON_KEYS}.items():
        if name not in values or values[name] is None:
            continue
        node = nested
        parts = key.split('.')
        for part in parts[:-1]:
            node = node.setdefault(part, {})
        node[parts[-1]] = values[name]
    return nested


def node_config(component: str, values: dict[str, Any]) -> RunConfig:
    """The run configuration with a node's parameter values merged in (ConfigError naming the key if bad)."""
    return load_run_config(config_file(), overrides(component, values))
