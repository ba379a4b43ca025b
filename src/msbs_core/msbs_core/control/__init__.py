"""Control laws (no ROS): the ControlLaw contract, six PD loops, LQG, allocation, the plugin registry."""
