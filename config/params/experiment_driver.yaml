# ROS parameters of the experiment_driver node (msbs_ros.nodes.experiment_driver). Schedules from
# config/sim.yaml (experiments.*).
/**/experiment_driver:   # any namespace (msbs launch --namespace)
  ros__parameters:
    diagnostics_period: 1.0
    experiment: step            # step | drag | hold
    duration: 0.0               # s; 0 = the experiment's own length
    start_timeout: 30.0
    progress_period: 5.0        # s of wall clock between progress lines; 0 = none (msbs launch --quiet)
