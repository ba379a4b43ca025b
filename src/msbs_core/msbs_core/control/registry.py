"""Controller plugins: control laws found by name through the Python entry-point group ``msbs.controllers``.

A plugin is a callable ``factory(sim) -> controller`` taking a :class:`~msbs_core.sim.simulation.Simulation`
(the run's plant model, sensor, amplifiers and allocator, built from the run configuration) and returning an
object with the interface of :class:`~msbs_core.control.pd.PDController`:

- ``step_tuple(t, y) -> (commands (8,) A, wrench demand (6,) N/N m, estimated external wrench (6,))`` with ``y``
  the measured pose ((7,) position + quaternion, or (6,) pose6) or None when no sample arrived this period;
- ``set_setpoint(pose, effective_time)``, ``setpoint`` (6,), ``reset()``, ``allocator`` (saturation flag), and
  ``_r`` / ``_y`` (active setpoint, last decoded measurement: what the in-process loop records).

Shipped (``src/msbs_core/setup.py``): ``pd`` (the six PD loops, the default) and ``lqr`` (full-state LQR with a
Kalman filter on the delay-augmented model, :mod:`msbs_core.control.lqr`).  A third-party package adds its own with

    entry_points={'msbs.controllers': ['mine = my_pkg.my_module:factory']}

and selects it with the controller node's ``controller`` parameter (or ``msbs launch --controller mine``).
"""
from __future__ import annotations

from collections.abc import Callable
from importlib.metadata import entry_points
from typing import Any

from msbs_core.errors import ConfigError

GROUP = 'msbs.controllers'
DEFAULT = 'pd'


def pd(sim) -> Any:
    """The six PD loops exactly as the in-process simulation builds them (plugin ``pd``)."""
    return sim.controller


def available() -> dict[str, Any]:
    """Plugin name -> entry point, for every installed plugin."""
    return {ep.name: ep for ep in entry_points(group=GROUP)}


def load(name: str, source: str = 'controller') -> Callable[[Any], Any]:
    """The factory of plugin ``name``; ConfigError (naming ``source``) if no such plugin is installed."""
    eps = available()
    if name not in eps:
        raise ConfigError(source, 'controller', f'no controller plugin {name!r} (entry-point group {GROUP})',
                          f'one of {sorted(eps)}')
    try:
        return eps[name].load()
    except Exception as exc:  # noqa: BLE001 - a broken plugin is a configuration problem, not a crash
        raise ConfigError(source, 'controller', f'plugin {name!r} ({eps[name].value}) does not load: {exc}') from None


def build(name: str, sim, source: str = 'controller') -> Any:
    """``load(name)(sim)``: the controller of plugin ``name`` for the simulation ``sim``."""
    return load(name, source)(sim)
