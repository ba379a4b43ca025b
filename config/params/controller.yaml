# ROS parameters of the controller node (msbs_ros.nodes.controller). Defaults from config/sim.yaml (control.*);
# bandwidth_hz, damping, kp, kd and setpoint can also be changed while running (refused if the loop would be
# unstable; the old value stays).
/**/controller:   # any namespace (msbs launch --namespace)
  ros__parameters:
    diagnostics_period: 1.0
    # bandwidth_hz: 10.0        # Hz
    # damping: 0.7
    # kp: [...]                 # N/m (x, y, z), N m/rad (roll, pitch, yaw); default: the design of bandwidth_hz
    # kd: [...]                 # N s/m, N m s/rad
    # setpoint: [0.0, 0.0, -0.04, 0.0, 0.0, 0.0]   # m, rad
