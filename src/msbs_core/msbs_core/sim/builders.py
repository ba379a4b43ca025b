"""One builder per component, from an explicit run configuration: the in-process loop, every node and the
emulated rig build their parts here, so they are the same parts.

A caller that changes a value (a node's ROS parameter, a sweep) passes it as an override of the run
configuration (``load_run_config(path, overrides)``), never through module state.  Each physical quantity has
one home (``src/msbs_core/docs/quantities.md``): the rig's (current limit, test section, gravity, the model's
mass and inertia) is the rig file, read here.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from msbs_core.components.amplifier import Amplifier
from msbs_core.components.envelope import OperatingRange
from msbs_core.components.force_models import CoilForceModel, ForceModel, LinearForceModel, load_coil_rig
from msbs_core.components.plant import Plant
from msbs_core.components.sensor import LaserSensor
from msbs_core.control.allocation import Allocator
from msbs_core.control.pd import PDController, PDDesign, design_pd
from msbs_core.errors import ConfigError
from msbs_core.paths import default_rig_file
from msbs_core.rig.paper import EQUILIBRIUM_DEPTH, DerivativeTable, load_table3
from msbs_core.rig.rig_file import RigSpec, load_rig_spec
from msbs_core.sim.run_config import RunConfig

if TYPE_CHECKING:  # scipy's linear algebra: imported by the LQR builder alone (0.2-0.5 s a process)
    from msbs_core.control.lqr import LQGController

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
    mass: float  #: kg (the rig file's model)
    inertia: np.ndarray  #: (3, 3) kg m^2, body frame (the rig file's model)
    equilibrium: np.ndarray  #: (6,) pose the table was taken at, m and rad
    gravity: float  #: m/s^2 (the rig file's)
    rig: object | None = None  #: the coil model (:class:`~msbs_core.rig.model.Rig`) when one is loaded
    bias: np.ndarray | None = None  #: (n_coils,) A held at the equilibrium (a rig of coils alone); None: zero


def rig_spec(cfg: RunConfig) -> RigSpec:
    """The rig file of this run (``plant.rig_file``, default the shipped paper rig), checked, SI."""
    return load_rig_spec(cfg['plant']['rig_file'] or default_rig_file())


def current_limit(cfg: RunConfig) -> float:
    """A per coil, for the allocator, the amplifier and the saturation counts alike: ``amplifier.limit`` when set
    (an override), else the rig file's ``max_current`` (the smallest coil's; one limit serves all eight)."""
    limit = cfg['amplifier']['limit']
    return float(limit) if limit is not None else min(c.max_current for c in rig_spec(cfg).coils)


def section_bounds(cfg: RunConfig) -> np.ndarray | None:
    """(3, 2) [[x_min, x_max], [y_min, y_max], [z_min, z_max]] m, rig frame, from the rig file's ``test_section``
    half-widths (centred on the rig origin); None (no walls) if the rig file gives none."""
    half = rig_spec(cfg).test_section
    keys = ('half_length_x', 'half_width_y', 'half_height_z')
    if not all(k in half for k in keys):
        return None
    return np.array([[-half[k], half[k]] for k in keys])


def config_value(cfg: RunConfig, dotted: str):
    """``cfg.get(dotted)``, with a null that stands for a quantity defined elsewhere resolved to it
    (``amplifier.limit``: :func:`current_limit`; ``plant.initial_pose``: :func:`initial_pose`, as a list)."""
    value = cfg.get(dotted)
    if value is None and dotted == 'amplifier.limit':
        return current_limit(cfg)
    if value is None and dotted == 'plant.initial_pose':
        return initial_pose(cfg).tolist()
    return value


def model_spec(cfg: RunConfig, model: str | None = None) -> ModelSpec:
    """Mass, inertia, equilibrium and derivative table of the configured force model (``model`` overrides
    ``plant.model``).  ``plant.table: paper`` takes Table 3 as printed at the paper's equilibrium (Sec. 3.3, 40 mm
    below the centre) with the rig file's model; otherwise the coil rig's own table at its computed equilibrium."""
    name = model or cfg['plant']['model']
    if name not in ('linear', 'coil'):
        raise ConfigError(cfg.source, 'plant.model', f'got {name!r}', "'linear' or 'coil'")
    if name == 'linear' and cfg['plant']['table'] == 'paper':
        rig = rig_spec(cfg)
        if len(rig.coils) != 8:
            raise ConfigError(cfg.source, 'plant.table', f"is 'paper' (Table 3, the paper's 8 coils) but the rig "
                              f'{rig.path} has {len(rig.coils)} coils', "'rig' (the rig's own derivative table)")
        return ModelSpec(name, load_table3(), rig.mass, rig.inertia.copy(),
                         np.array([0.0, 0.0, -EQUILIBRIUM_DEPTH, 0.0, 0.0, 0.0]), rig.gravity)
    rig = load_coil_rig(cfg['plant']['rig_file'])
    bias = rig.bias_currents
    return ModelSpec(name, rig.derivative_table(), float(rig.mass), np.asarray(rig.inertia, dtype=float),
                     np.asarray(rig.equilibrium, dtype=float).reshape(6), float(rig.gravity), rig,
                     bias if np.any(bias != 0.0) else None)


def initial_pose(cfg: RunConfig, spec: ModelSpec | None = None) -> np.ndarray:
    """(6,) m, rad: where the model starts at rest, ``plant.initial_pose`` or (null) the equilibrium."""
    pose = cfg['plant']['initial_pose']
    return np.array(cfg.vector('plant.initial_pose')) if pose is not None else (spec or model_spec(cfg)).equilibrium


def control_period(cfg: RunConfig) -> float:
    """s, 1 / control.rate."""
    return 1.0 / cfg.number('control.rate', positive=True)


def build_force_model(cfg: RunConfig, spec: ModelSpec) -> ForceModel:
    if spec.name == 'linear':
        return LinearForceModel(spec.table, spec.equilibrium, spec.mass * spec.gravity, spec.bias)
    return CoilForceModel(spec.rig)


def build_plant(cfg: RunConfig, spec: ModelSpec | None = None, engine: str = 'kernel', warm_up: bool = True) -> Plant:
    """The 6-DOF plant at rest at its initial pose, in the rig's test section, with the configured force model;
    ``engine`` 'kernel' (the compiled per-period step, loaded now unless ``warm_up`` is False) or 'python'."""
    spec = spec or model_spec(cfg)
    p = cfg['plant']
    return Plant(build_force_model(cfg, spec), spec.mass, spec.inertia, gravity=spec.gravity,
                 substeps=p['substeps'], bounds=section_bounds(cfg), body_radius=p['body']['radius'],
                 body_length=p['body']['length'], equilibrium=initial_pose(cfg, spec), engine=engine,
                 warm_up=warm_up)


def build_operating_range(cfg: RunConfig, spec: ModelSpec | None = None) -> OperatingRange:
    """The rig file's operating range (``rig.model.operating_range``) about the model's operating point."""
    spec = spec or model_spec(cfg)
    return OperatingRange(spec.equilibrium, rig_spec(cfg).operating_range)


def build_sensor(cfg: RunConfig, seed: int, noise: bool = True) -> LaserSensor:
    """The laser sensor on the sensor's share of the run seed (``noise=False``: no noise, no quantisation)."""
    s = cfg['sensor']
    std = np.array(cfg.vector('sensor.noise_std')) if noise else np.zeros(6)
    res = np.array(cfg.vector('sensor.resolution')) if noise else np.zeros(6)
    return LaserSensor(s['rate'], std, res, s['latency'], component_seeds(seed)['sensor'])


def current_lag(cfg: RunConfig) -> float:
    """s, ``amplifier.tau``, or (null) the largest L/R of the rig's coils (rig file's electrical data)."""
    tau = cfg['amplifier']['tau']
    if tau is not None:
        return float(tau)
    coils = rig_spec(cfg).coils
    if any(c.resistance is None or c.inductance is None or c.resistance == 0 for c in coils):
        raise ConfigError(cfg.source, 'amplifier.tau', 'is null but the rig file gives no resistance and inductance '
                          'for every coil', 'a lag in s, or coil electrical data in the rig file')
    return max(c.inductance / c.resistance for c in coils)


def build_amplifier(cfg: RunConfig) -> Amplifier:
    """One amplifier per coil of the rig: transport delay, current lag, :func:`current_limit`, and the rig file's
    supply voltage limit with the coils' R and L (none when the rig file sets no ``supply_voltage``)."""
    a = cfg['amplifier']
    coils = rig_spec(cfg).coils
    volts = [c.supply_voltage for c in coils if c.supply_voltage is not None]
    if not volts:
        return Amplifier(control_period(cfg), a['delay'], current_lag(cfg), current_limit(cfg), len(coils))
    return Amplifier(control_period(cfg), a['delay'], current_lag(cfg), current_limit(cfg), len(coils),
                     voltage_limit=min(volts), resistance=[c.resistance for c in coils],
                     inductance=[c.inductance for c in coils])


def build_allocator(cfg: RunConfig, spec: ModelSpec) -> Allocator:
    """Minimum-norm allocation of the model's current gain, scaled at :func:`current_limit`."""
    return Allocator(spec.table.current_gain, current_limit(cfg), where=rig_spec(cfg).path, bias=spec.bias)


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
                     loop_delay=loop_delay(cfg), current_lag=current_lag(cfg),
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
    from msbs_core.control.lqr import LQGController, design_lqg

    spec = spec or model_spec(cfg)
    dt = control_period(cfg)
    sensor, amplifier = build_sensor(cfg, 0), build_amplifier(cfg)
    design = design_lqg(spec.table.stiffness, spec.mass, spec.inertia, dt=dt, delay_periods=amplifier.delay_periods,
                        latency_periods=sensor.delay_samples if sensor.rate * dt >= 1 - 1e-9 else 0,
                        current_lag=amplifier.tau, noise_std=sensor.noise_std, resolution=sensor.resolution)
    return LQGController(design, build_allocator(cfg, spec), spec.table.stiffness, spec.equilibrium,
                         np.array(cfg.vector('control.operating_range')))
