# Run configuration of the closed-loop simulator (`msbs sim`, msbs_core.sim). SI units, REP 103 rig frame
# (x along the flow, y left, z up, origin at the rig centre). The paper states none of the sensor, gain or
# amplifier figures below; each default says where it comes from. A user file only needs the keys it changes
# (it is merged over this one). The rig's own quantities (coil current limit, test section, gravity, the model's
# mass and inertia) live in the rig file (plant.rig_file), not here.
control:
  rate: 1000.0                  # Hz, control period 1 ms (a typical MSBS microcontroller loop)
  bandwidth_hz: 10.0            # closed-loop natural frequency of every axis (design target)
  damping: 0.7                  # closed-loop damping ratio of every axis (design target)
  derivative_filter_hz: 100.0   # first-order filter on the measured rate (10x the bandwidth)
  feedforward: stiffness        # stiffness | none: cancel K (setpoint - equilibrium) so steps settle exactly
  min_phase_margin_deg: 20.0    # designs below these margins are refused
  min_gain_margin_db: 3.0
  # setpoints are clamped to equilibrium +- these half-widths (m, rad): the 10 mm / 10 deg of Table 3's rows
  operating_range: [0.010, 0.010, 0.010, 0.17453, 0.17453, 0.17453]
  gains: null                   # or {kp: [6 numbers], kd: [6 numbers]} to override the design formula
plant:
  model: linear                 # linear (derivative table) | coil (coil model, exact once per control period)
  table: paper                  # paper: Table 3 as printed | rig: the table computed from the coil rig
  substeps: 2                   # RK4 steps per control period (accuracy: README "Simulation")
  initial_pose: null            # m, rad: start at rest here; null: at the equilibrium (table paper: Sec. 3.3)
  rig_file: null                # the rig file (default: the shipped paper rig, config/paper_rig.yaml)
  body:                         # the cylinder model; sized from Table 1's inertia as a solid cylinder
    radius: 0.0275
    length: 0.119
  stop_on_touchdown: true
sensor:
  rate: 1000.0                  # Hz
  # 1 sigma noise: 2 um per translation (triangulation laser sensors at kHz rates); angles sqrt(2)*2 um over
  # the baseline of the sensor pair (roll 55 mm, pitch and yaw 80 mm)
  noise_std: [2.0e-6, 2.0e-6, 2.0e-6, 5.1e-5, 3.5e-5, 3.5e-5]
  resolution: [1.0e-6, 1.0e-6, 1.0e-6, 1.8e-5, 1.25e-5, 1.25e-5]
  latency: 0.001                # s, one control period
amplifier:
  delay: 0.001                  # s transport delay (computation + DAC), whole control periods
  tau: 0.001                    # s effective current lag of a current-controlled amplifier (bare coil L/R ~6 ms)
  limit: null                   # A per coil; null: the rig file's max_current (20 A). Set only to override it
experiments:
  step:                         # Fig. 14: each DOF steps up, holds, steps back, in turn
    settle: 0.5                 # s before the first step
    amplitude: [0.001, 0.001, 0.001, 0.017453, 0.017453, 0.017453]   # 1 mm, 1 deg
    hold: 1.0                   # s up, then s back at the equilibrium; the RMSE window of a DOF is 2 x hold
  drag:                         # Fig. 15: static drag levels along +x, in sequence
    levels: [0.2, 0.4, 0.6, 0.8, 1.0]   # N
    settle: 0.5                 # s after each change before averaging
    average: 1.0                # s averaging window
  calibrate:
    full_scale: [1.0, 1.0, 1.0, 0.01, 0.01, 0.01]   # N, N m: random loads uniform in +- full scale
    fit_loads: 30
    test_loads: 10
    settle: 0.3
    average: 0.5
    pitch_deg: [-8.0, -4.0, 0.0, 4.0, 8.0]          # gravity calibration of the axial channel (JAXA style)
