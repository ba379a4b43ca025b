# ROS parameters of the laser_sensor node (msbs_ros.nodes.laser_sensor). Defaults from config/sim.yaml (sensor.*).
/**/laser_sensor:   # any namespace (msbs launch --namespace)
  ros__parameters:
    diagnostics_period: 1.0
    seed: 0                     # run seed; the sensor uses its share (msbs_core.sim.simulation.component_seeds)
    # rate: 1000.0              # Hz
    # noise_std: [2.0e-6, 2.0e-6, 2.0e-6, 5.1e-5, 3.5e-5, 3.5e-5]     # m, rad (1 sigma)
    # resolution: [1.0e-6, 1.0e-6, 1.0e-6, 1.8e-5, 1.25e-5, 1.25e-5]  # m, rad
    # latency: 0.001            # s
