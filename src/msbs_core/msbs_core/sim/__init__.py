"""The closed loop and its experiments (no ROS): builders, the one-process loop, the batch, schedules, reports."""
