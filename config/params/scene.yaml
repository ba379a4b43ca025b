# ROS parameters of the scene node (msbs_ros.nodes.scene): the rig as visualization_msgs/MarkerArray on
# /msbs/scene for RViz and Foxglove. Geometry from the rig file and config/sim.yaml (plant.body).
/**/scene:   # any namespace (msbs launch --namespace)
  ros__parameters:
    diagnostics_period: 1.0
    display_rate: 30.0          # Hz (wall clock), decoupled from the control rate
    show_measured: true         # the measured pose as a translucent ghost
