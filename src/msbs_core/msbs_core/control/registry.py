"""Control-law plugins, found by name in the Python entry-point group ``msbs.controllers``.

A plugin is ``factory(cfg: RunConfig, spec: ModelSpec) -> ControlLaw`` (see :mod:`msbs_core.control.law` and
:mod:`msbs_core.sim.builders`).  Shipped: ``pd`` (six PD loops, the default) and ``lqr`` (LQG).  A package adds
its own with ``entry_points={'msbs.controllers': ['mine = my_pkg.my_module:factory']}``.
"""
from __future__ import annotations

from collections.abc import Callable
from importlib.metadata import entry_points
from typing import Any

from msbs_core.control.law import ControlLaw
from msbs_core.errors import ConfigError

GROUP = 'msbs.controllers'
DEFAULT = 'pd'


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


def build(name: str, cfg, spec, source: str = 'controller') -> ControlLaw:
    """``load(name)(cfg, spec)``: the control law of plugin ``name`` for this run configuration and model;
    ConfigError if what the plugin returns does not meet :class:`~msbs_core.control.law.ControlLaw`."""
    law = load(name, source)(cfg, spec)
    if not isinstance(law, ControlLaw):
        missing = [m for m in ('step', 'step_tuple', 'set_setpoint', 'setpoint', 'last_measurement', 'reset',
                               'allocator', 'design') if not hasattr(law, m)]
        raise ConfigError(source, 'controller', f'plugin {name!r} returned {type(law).__name__} without {missing}',
                          'an object meeting msbs_core.control.law.ControlLaw')
    return law
