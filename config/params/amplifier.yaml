# ROS parameters of the amplifier node (msbs_ros.nodes.amplifier). Defaults from config/sim.yaml (amplifier.*).
/**/amplifier:   # any namespace (msbs launch --namespace)
  ros__parameters:
    diagnostics_period: 1.0
    # delay: 0.001              # s, transport delay (whole periods)
    # tau: 0.001                # s, current lag
    # limit: 20.0               # A per coil (settable while running); default: the rig file's max_current
