# Table 3 of the paper, exactly as printed: changes of the magnetic forces and moments with respect to the
# changes of the state and input variables, at the zero-current weight equilibrium.
# Frame: the paper's table frame (x along the model axis, z DOWN as in Eq. 2, y = z cross x; right-handed).
# Units: forces in gf, moments in gf*cm, per the row's step (10 mm, 10 deg or 20 A).
# The conversion to SI and to the REP 103 rig frame is msbs_core.units.paper_table_to_si().
# Known misprint (kept as printed here): dI7 row, dFX = -146.255; its three mirror entries read 146.225.
source: "Development of a Simulator of a Magnetic Suspension and Balance System, Table 3"
frame: paper
units: {force: gf, moment: gf*cm, length_step: 10 mm, angle_step: 10 deg, current_step: 20 A}
columns: [dFX, dFY, dFZ, dMX, dMY, dMZ]
rows:
  dX:   [61.901, 0, 0, 0, -449.999, 0]
  dY:   [0, 52.314, 0, 250.654, 0, 0]
  dZ:   [0, 0, -114.840, 0, 0, 0]
  dthX: [0, 44.037, 0, 103.976, 0, 0]
  dthY: [-78.591, 0, 0, 0, 483.548, 0]
  dthZ: [0, 0, 0, 0, 0, 0]
  dI0:  [-47.037, -43.882, -38.946, 331.787, -395.964, 29.990]
  dI1:  [47.037, -43.882, -38.946, 331.787, 395.964, -29.990]
  dI2:  [47.037, 43.882, -38.946, -331.787, 395.964, 29.990]
  dI3:  [-47.037, 43.882, -38.946, -331.787, -395.964, -29.990]
  dI4:  [-146.225, -129.696, 28.511, -858.986, 1079.936, 157.755]
  dI5:  [146.225, -129.696, 28.511, -858.986, -1079.936, -157.755]
  dI6:  [146.225, 129.696, 28.511, 858.986, -1079.936, 157.755]
  dI7:  [-146.255, 129.696, 28.511, 858.986, 1079.936, -157.755]
