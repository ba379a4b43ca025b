"""The rig's components (no ROS): plant, laser sensor, amplifiers, force models, watchdog, rotations."""
