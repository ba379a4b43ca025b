# ROS parameters of the plant node (msbs_ros.nodes.plant). Physical defaults come from config/sim.yaml (the
# in-process simulation reads the same file); set a key here only to differ from it.
/**/plant:   # any namespace (msbs launch --namespace)
  ros__parameters:
    diagnostics_period: 1.0     # s, /diagnostics publication (wall clock)
    start_timeout: 30.0         # s, lockstep: wait this long for the graph to match
    # substeps: 2               # RK4 sub-steps per control period            (sim.yaml plant.substeps)
    # initial_pose: [0.0, 0.0, -0.04, 0.0, 0.0, 0.0]   # m, rad               (sim.yaml plant.initial_pose; null: the equilibrium)
