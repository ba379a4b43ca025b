"""The sim core's run configuration, seen from the nodes: parameter defaults and component builders.

The in-process simulation and the ROS graph must be built from the same numbers, so every node declares its
ROS parameters with defaults read from the same run configuration (``msbs_core.sim.run_config.load_run_config``:
the shipped ``config/sim.yaml``, or the file ``$MSBS_SIM_CONFIG`` names, merged over it), and builds its core
component with the core's own builder (``msbs_core.sim.simulation``) from that configuration with the node's
parameter values merged in as overrides.  A ROS params file or ``-p`` then changes single values.
"""
from __future__ import annotations

import os
from functools import lru_cache
from typing import Any

import numpy as np
from msbs_core.sim.run_config import RunConfig, load_run_config

#: node parameter -> dotted key of the run configuration
PARAM_KEYS: dict[str, dict[str, str]] = {
    'plant': {'substeps': 'plant.substeps', 'initial_pose': 'plant.equilibrium'},
    'laser_sensor': {'rate': 'sensor.rate', 'noise_std': 'sensor.noise_std', 'resolution': 'sensor.resolution',
                     'latency': 'sensor.latency'},
    'controller': {'bandwidth_hz': 'control.bandwidth_hz', 'damping': 'control.damping'},
    'amplifier': {'delay': 'amplifier.delay', 'tau': 'amplifier.tau', 'limit': 'amplifier.limit'},
}


@lru_cache(maxsize=4)
def run_config(path: str | None = None) -> RunConfig:
    """The run configuration (``$MSBS_SIM_CONFIG`` over the shipped one when ``path`` is None)."""
    return load_run_config(path or os.environ.get('MSBS_SIM_CONFIG') or None)


def _get(cfg: RunConfig, dotted: str) -> Any:
    node: Any = cfg.doc
    for part in dotted.split('.'):
        node = node[part]
    return node


def component_defaults(component: str) -> dict[str, Any]:
    """Parameter defaults of one node ('plant', 'laser_sensor', 'controller', 'amplifier')."""
    cfg = run_config()
    out = {name: _get(cfg, key) for name, key in PARAM_KEYS[component].items()}
    out['control_rate'] = float(cfg['control']['rate'])
    return out


def overrides(component: str, values: dict[str, Any]) -> dict:
    """Node parameter values -> a nested override dict for ``load_run_config``."""
    nested: dict = {}
    keys = {**PARAM_KEYS[component], 'control_rate': 'control.rate'}
    for name, key in keys.items():
        if name not in values:
            continue
        node = nested
        parts = key.split('.')
        for part in parts[:-1]:
            node = node.setdefault(part, {})
        node[parts[-1]] = values[name]
    return nested


#: the node's control_rate parameter (set by GraphNode before the component is built)
_CONTROL_RATE: dict[str, float] = {}


def simulation(component: str | None = None, values: dict[str, Any] | None = None, seed: int = 0):
    """The core's :class:`~msbs_core.sim.simulation.Simulation` for the run configuration with a node's parameter
    values merged in; a node takes its one component from it, built exactly as the in-process run builds it."""
    from msbs_core.sim.simulation import Simulation

    cfg = run_config()
    if component is not None and values is not None:
        values = {**values}
        values.setdefault('control_rate', _CONTROL_RATE.get('value'))
        values = {k: v for k, v in values.items() if v is not None}
        cfg = load_run_config(os.environ.get('MSBS_SIM_CONFIG') or None, overrides(component, values))
    return Simulation(cfg, seed=seed)


class ControllerFactory:
    """The PD controller as the core's Simulation builds it, plus run-time redesigns (gain changes)."""

    def __init__(self) -> None:
        self.sim = simulation()
        self.cfg = self.sim.config
        self.equilibrium = np.array(self.sim.spec.equilibrium, dtype=float)

    def design(self, gains: dict | None, bandwidth_hz: float | None = None, damping: float | None = None):
        """design_pd with the run's plant and delays (as Simulation calls it); UnstableDesignError if the margins
        fail."""
        from msbs_core.control.pd import design_pd

        sim, c = self.sim, self.cfg['control']
        s, a = self.cfg['sensor'], self.cfg['amplifier']
        if gains is None and bandwidth_hz is None and damping is None:
            return sim.design
        return design_pd(sim.spec.table.stiffness, sim.spec.mass, sim.spec.inertia,
                         bandwidth_hz=float(c['bandwidth_hz'] if bandwidth_hz is None else bandwidth_hz),
                         damping=float(c['damping'] if damping is None else damping), dt=sim.dt,
                         loop_delay=s['latency'] + sim.amplifier.delay_periods * sim.dt, current_lag=a['tau'],
                         derivative_filter_hz=c['derivative_filter_hz'],
                         min_phase_margin_deg=c['min_phase_margin_deg'], min_gain_margin_db=c['min_gain_margin_db'],
                         gains=gains if gains is not None else c['gains'])

    def controller(self, gains: dict | None = None):
        controller = self.sim.controller
        if gains is not None:
            self.apply_design(controller, self.design(gains))
        return controller

    @staticmethod
    def apply_design(controller, design) -> None:
        """Swap the gains of a running controller without resetting its filters (adapter over PDController's
        internals until the core offers a public ``set_design``)."""
        controller.design = design
        controller._kp = tuple(float(v) for v in design.kp)
        controller._kd = tuple(float(v) for v in design.kd)
