"""The components' public contracts: ControlLaw, the command queue, the allocator/amplifier limit, the
plant's generated code in both dialects."""
from __future__ import annotations

import math

import numpy as np
import pytest
from msbs_core.components.command_queue import CommandQueue
from msbs_core.components.rk4_code import ArrayDialect
from msbs_core.control import registry
from msbs_core.control.law import ControlLaw
from msbs_core.errors import ConfigError, InputError
from msbs_core.sim.builders import build_amplifier, build_controller, build_lqr_controller, build_plant, model_spec
from msbs_core.sim.run_config import load_run_config

CFG = load_run_config()
SPEC = model_spec(CFG)


@pytest.mark.parametrize('build', [build_controller, build_lqr_controller])
def test_shipped_laws_meet_the_contract(build):
    law = build(CFG, SPEC)
    assert isinstance(law, ControlLaw)
    assert law.last_measurement is None and law.setpoint == tuple(SPEC.equilibrium.tolist())
    law.set_setpoint(SPEC.equilibrium + [0.001, 0, 0, 0, 0, 0], 0.002)
    law.step_tuple(0.0, tuple(SPEC.equilibrium.tolist()))
    assert law.setpoint[0] == SPEC.equilibrium[0] and law.last_measurement == tuple(SPEC.equilibrium.tolist())
    law.step_tuple(0.002 - 5e-10, None)  # due within 1e-9 s
    assert law.setpoint[0] == pytest.approx(SPEC.equilibrium[0] + 0.001)
    law.reset()
    assert law.last_measurement is None and law.setpoint == tuple(SPEC.equilibrium.tolist())


def test_a_plugin_that_breaks_the_contract_is_refused(monkeypatch):
    monkeypatch.setattr(registry, 'load', lambda name, source: lambda cfg, spec: object())
    with pytest.raises(ConfigError, match='without'):
        registry.build('broken', CFG, SPEC)


def test_command_queue_orders_by_time_then_arrival():
    q = CommandQueue('thing')
    for value, t in (('c', 0.002), ('a', 0.001), ('b', 0.001), ('d', 0.003)):
        q.push(value, t)
    assert q.pop_due(0.0) is None and len(q) == 4
    assert q.pop_due(0.001 - 5e-10) == 'b'  # ties: the later arrival wins; due within 1e-9 s
    assert q.pop_due(0.0025) == 'c' and len(q) == 1
    q.clear()
    assert q.pop_due(1.0) is None
    with pytest.raises(InputError, match='thing effective_time'):
        q.push('x', math.nan)


def test_current_limit_is_settable_and_checked():
    law, amp = build_controller(CFG, SPEC), build_amplifier(CFG)
    for component in (law.allocator, amp):
        component.limit = 5.0
        assert component.limit == 5.0
        with pytest.raises(InputError):
            component.limit = 0.0
    big = law.allocator.allocate_list((50.0, 0.0, 0.0, 0.0, 0.0, 0.0))
    assert max(abs(v) for v in big) == pytest.approx(5.0) and law.allocator.saturated
    assert max(abs(v) for v in amp.step_list([20.0] * 8)) <= 5.0


def test_array_form_of_the_plant_code_has_no_branches_and_matches_the_scalar_form():
    plant = build_plant(CFG, SPEC)
    array_src = plant.rk4_source(ArrayDialect())
    assert ' if ' not in array_src and 'else' not in array_src and 'where(' in array_src
    rk4 = plant.integrator(ArrayDialect())
    rng = np.random.default_rng(4)
    x = np.array(plant.state_tuple()) + np.concatenate([rng.normal(scale=1e-3, size=3), np.zeros(4),
                                                         rng.normal(scale=1e-2, size=6)])
    xs = np.tile(x, (3, 1))
    xs[1, 3:7] = [0.0, 0.0, 0.0, -1.0]  # q and -q: the rotation-vector branch taken differently per seed
    c = plant.period_constants(plant.force_model.constant_wrench(rng.normal(size=(3, 8))).T, (0.0,) * 6)
    with np.errstate(divide='ignore', invalid='ignore'):  # where() discards the branch not taken
        got = np.array(rk4(tuple(xs[:, j].copy() for j in range(13)), 5e-4, 2, c, None))
    for n in range(3):
        ref = plant.integrator()(tuple(xs[n].tolist()), 5e-4, 2, tuple(float(v[n]) for v in c), None)
        assert got[:, n].tolist() == list(ref)
