"""ROS 2 wrappers of the MSBS core: nodes, launch scripts, bag tools, hardware interfaces."""
