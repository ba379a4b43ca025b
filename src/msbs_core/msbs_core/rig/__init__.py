"""The rig: its description (config), the coil model of the magnetic wrench, equilibrium, linearisation."""
from msbs_core.rig.model import Rig, load_rig, pose6_from, rotation_from_pose6

__all__ = ['Rig', 'load_rig', 'pose6_from', 'rotation_from_pose6']
