"""The rig: its description (config), the coil model of the magnetic wrench, equilibrium, linearisation.

The coil model (:mod:`msbs_core.rig.model`, with scipy's rotations and special functions) is imported on first use
of one of its names, so a run of the linear model on Table 3 does not pay for it."""
from __future__ import annotations

__all__ = ['Rig', 'load_rig', 'pose6_from', 'rotation_from_pose6']


def __getattr__(name: str):
    if name in __all__:
        from msbs_core.rig import model
        return getattr(model, name)
    raise AttributeError(f'module {__name__!r} has no attribute {name!r}')
