"""Closed-loop 6-DOF simulation core (no ROS): plant, laser sensors, PD loops, allocation, amplifiers, and
the paper's experiments.  See notes/sim_api.md for the period order shared with the ROS lockstep graph.

Modules: force_models (linear / coil), plant (rigid body, RK4, touchdown events), sensor, controller (design,
margins, PD law), allocation, amplifier, config (run configuration), simulation (one-process loop),
experiments (schedules and analysis), plots, rotation.
"""
