"""One builder per component, from an explicit run configuration: the in-process loop, every node and the
emulated rig build their parts here, so they are the same parts.

A caller that changes a value (a node's ROS parameter, a sweep) passes it as an override of the run
configuration (``load_run_config(path, overrides)``), never through module state.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from msbs_core import units
from msbs_core.components.amplifier import Amplifier
from msbs_core.components.force_models import CoilForceModel, ForceModel, LinearForceModel, load_coil_rig
from msbs_core.components.plant import Plant
from msbs_core.components.sensor import LaserSensor
from msbs_core.control.allocation import Allocator
from msbs_core.control.lqr import LQGController, design_lqg
from msbs_core.control.pd import PDController, PDDesign, design_pd
from msbs_core.errors import ConfigError
from msbs_core.rig.paper import MODEL_INERTIA, MODEL_MASS, DerivativeTable, load_table3
from msbs_core.sim.run_config import RunConfig

COMPONENTS = ('sensor', 'amplifier', 'plant', 'experiment')


def component_seeds(seed: int) -> dict[str, np.random.SeedSequence]:
    """The per-component seed sequences of a run seed: ``SeedSequence(seed).spawn(4)`` in the order of
    :data:`COMPONENTS` (a fixed order, so adding noise to one component never changes another's stream)."""
    return dict(zip(COMPONENTS, np.random.SeedSequence(int(seed)).spawn(len(COMPONENTS)), strict=True))


@dataclass(frozen=True)
class ModelSpec:
    """What a run needs to know about the suspended model and its linearisation."""

    name: str  #: force model: 'linear' | 'coil'
    table: DerivativeTable
    mass: float  #: kg
    inertia: np.ndarray  #: (3, 3) kg m^2, body frame
    equilibrium: np.ndarray  #: (6,) pose the table was taken at, m and rad
    rig: object | None = None  #: the coil model (:class:`~msbs_core.rig.model.Rig`) when one is loaded


def model_spec(cfg: RunConfig, model: str | None = None) -> ModelSpec:
    """Mass, inertia, equilibrium and derivative table of the configured force model (``model`` overrides
    ``plant.model``)."""
    name = model or cfg['plant']['model']
    if name not in ('linear', 'coil'):
        raise ConfigError(cfg.source, 'plant.model', f'got {name!r}', "'linear' or 'coil'")
    if name == 'linear' and cfg['plant']['table'] == 'paper':
        return ModelSpec(name, load_table3(), MODEL_MASS, MODEL_INERTIA.copy(),
                         np.array(cfg.vector('plant.equilibrium')))
    rig = load_coil_rig(cfg['plant']['rig_file'])
    return ModelSpec(name, rig.derivative_table(), float(rig.mass), np.asarray(rig.inertia, dtype=float),
                     np.asarray(rig.equilibrium, dtype=float).reshape(6), rig)


def control_period(cfg: RunConfig) -> float:
    """s, 1 / control.rate."""
    return 1.0 / cfg.number('control.rate', positive=True)


def build_force_model(cfg: RunConfig, spec: ModelSpec) -> ForceModel:
    if spec.name == 'linear':
        return LinearForceModel(spec.table, spec.equilibrium, spec.mass * units.G0)
    return CoilForceModel(spec.rig)


def build_plant(cfg: RunConfig, spec: ModelSpec | None = None) -> Plant:
    """The 6-DOF plant at the configured equilibrium, with the configured test section and force model."""
    spec = spec or model_spec(cfg)
    p = cfg['plant']
    bounds = [cfg.vector(f'plant.test_section.{a}', 2) for a in 'xyz']
    return Plant(build_force_model(cfg, spec), spec.mass, spec.inertia, gravity=units.G0, substeps=p['substeps'],
                 bounds=bounds, body_radius=p['body']['radius'], body_length=p['body']['length'],
                 equilibrium=spec.equilibrium)


def build_sensor(cfg: RunConfig, seed: int, noise: bool = True) -> LaserSensor:
    """The laser sensor on the sensor's share of the run seed (``noise=False``: no noise, no quantisation)."""
    s = cfg['sensor']
    std = np.array(cfg.vector('sensor.noise_std')) if noise else np.zeros(6)
    res = np.array(cfg.vector('sensor.resolution')) if noise else np.zeros(6)
    return LaserSensor(s['rate'], std, res, s['latency'], component_seeds(seed)['sensor'])


def build_amplifier(cfg: RunConfig) -> Amplifier:
    a = cfg['amplifier']
    return Amplifier(control_period(cfg), a['delay'], a['tau'], a['limit'])


def build_allocator(cfg: RunConfig, spec: ModelSpec) -> Allocator:
    return Allocator(spec.table.current_gain, cfg['amplifier']['limit'])


def loop_delay(cfg: RunConfig) -> float:
    """s, sensor latency + the amplifiers' transport delay in whole periods (what the PD design must absorb)."""
    dt = control_period(cfg)
    return cfg['sensor']['latency'] + round(cfg['amplifier']['delay'] / dt) * dt


def build_design(cfg: RunConfig, spec: ModelSpec | None = None, *, gains: dict | None = None,
                 bandwidth_hz: float | None = None, damping: float | None = None) -> PDDesign:
    """The six PD loops' gains and margins for this configuration; ``gains``/``bandwidth_hz``/``damping`` override
    ``control.*``.  UnstableDesignError (naming axis and margin) if the loop would not be stable."""
    spec = spec or model_spec(cfg)
    c = cfg['control']
    return design_pd(spec.table.stiffness, spec.mass, spec.inertia,
                     bandwidth_hz=float(c['bandwidth_hz'] if bandwidth_hz is None else bandwidth_hz),
                     damping=float(c['damping'] if damping is None else damping), dt=control_period(cfg),
                     loop_delay=loop_delay(cfg), current_lag=cfg['amplifier']['tau'],
                     derivative_filter_hz=c['derivative_filter_hz'], min_phase_margin_deg=c['min_phase_margin_deg'],
                     min_gain_margin_db=c['min_gain_margin_db'], gains=gains if gains is not None else c['gains'])


def build_controller(cfg: RunConfig, spec: ModelSpec | None = None, design: PDDesign | None = None) -> PDController:
    """The six PD loops with allocation and stiffness feed-forward (the plugin ``pd``)."""
    spec = spec or model_spec(cfg)
    design = design or build_design(cfg, spec)
    return PDController(design, build_allocator(cfg, spec), spec.table.stiffness, spec.table.current_gain,
                        spec.equilibrium, control_period(cfg), np.array(cfg.vector('control.operating_range')),
                        cfg['control']['feedforward'])


def build_lqr_controller(cfg: RunConfig, spec: ModelSpec | None = None) -> LQGController:
    """LQR with a Kalman filter on the delay-augmented model of this plant, sensor and amplifiers (plugin ``lqr``)."""
    spec = spec or model_spec(cfg)
    dt = control_period(cfg)
    sensor, amplifier = build_sensor(cfg, 0), build_amplifier(cfg)
    design = design_lqg(spec.table.stiffness, spec.mass, spec.inertia, dt=dt, delay_periods=amplifier.delay_periods,
                        latency_periods=sensor.delay_samples if sensor.rate * dt >= 1 - 1e-9 else 0,
                        current_lag=amplifier.tau, noise_std=sensor.noise_std, resolution=sensor.resolution)
    return LQGController(design, build_allocator(cfg, spec), spec.table.stiffness, spec.equilibrium,
                         np.array(cfg.vector('control.operating_range')))
