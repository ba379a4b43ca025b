"""MSBS simulator core: physics, rig model, simulation. Knows nothing of ROS."""
