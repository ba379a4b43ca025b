# 12 coils (6 above, 6 below), axes tilted 20 deg, no permanent magnets: bias currents hold the weight
# Test data for the any-rig tests (test/design); SI unless a value carries its unit.
rig:
  name: rig12
  test_section: {half_width_y: 0.200, half_height_z: 0.165, half_length_x: 0.300}
  electromagnets:
    radius: 80 mm
    turns: 600
    max_current: 30 A
    wire_diameter: 1.2 mm
    wire_material: copper
    winding_width: 30 mm
    winding_height: 30 mm
    coils:
      - {name: coil0, center: [0.094752, 0.094752, 0.185000], axis: [-0.241845, -0.241845, -0.939693]}
      - {name: coil1, center: [-0.034682, 0.129434, 0.185000], axis: [0.088521, -0.330366, -0.939693]}
      - {name: coil2, center: [-0.129434, 0.034682, 0.185000], axis: [0.330366, -0.088521, -0.939693]}
      - {name: coil3, center: [-0.094752, -0.094752, 0.185000], axis: [0.241845, 0.241845, -0.939693]}
      - {name: coil4, center: [0.034682, -0.129434, 0.185000], axis: [-0.088521, 0.330366, -0.939693]}
      - {name: coil5, center: [0.129434, -0.034682, 0.185000], axis: [-0.330366, 0.088521, -0.939693]}
      - {name: coil6, center: [0.034682, 0.129434, -0.185000], axis: [-0.088521, -0.330366, -0.939693]}
      - {name: coil7, center: [-0.094752, 0.094752, -0.185000], axis: [0.241845, -0.241845, -0.939693]}
      - {name: coil8, center: [-0.129434, -0.034682, -0.185000], axis: [0.330366, 0.088521, -0.939693]}
      - {name: coil9, center: [-0.034682, -0.129434, -0.185000], axis: [0.088521, 0.330366, -0.939693]}
      - {name: coil10, center: [0.094752, -0.094752, -0.185000], axis: [-0.241845, 0.241845, -0.939693]}
      - {name: coil11, center: [0.129434, 0.034682, -0.185000], axis: [-0.330366, -0.088521, -0.939693]}
  model:                          # the paper's cylinder model (Table 1) and its two NdFeB magnets
    mass: 886.47 g
    inertia: [335569.75 g*mm^2, 1220414.71 g*mm^2, 1189679.71 g*mm^2]
    equilibrium_guess: [0, 0, -0.040]
    magnets:
      - {name: nd_front, center: [0.0275, 0, 0], axis: [0, 0, 1], outer_diameter: 35 mm, thickness: 40 mm,
         remanence: 1.39 T}
      - {name: nd_rear, center: [-0.0275, 0, 0], axis: [0, 0, 1], outer_diameter: 35 mm, thickness: 40 mm,
         remanence: 1.39 T}
