# 10 coils on two staggered rings (5 above, 5 below), axes tilted 20 deg; the paper's magnets
# Test data for the any-rig tests (test/design); SI unless a value carries its unit.
rig:
  name: rig10
  test_section: {half_width_y: 0.200, half_height_z: 0.165, half_length_x: 0.300}
  electromagnets:
    radius: 80 mm
    turns: 255
    max_current: 20 A
    wire_diameter: 1.2 mm
    wire_material: copper
    winding_width: 20 mm
    winding_height: 20 mm
    coils:
      - {name: coil0, center: [0.094752, 0.094752, 0.185000], axis: [-0.241845, -0.241845, -0.939693]}
      - {name: coil1, center: [-0.060835, 0.119395, 0.185000], axis: [0.155274, -0.304742, -0.939693]}
      - {name: coil2, center: [-0.132350, -0.020962, 0.185000], axis: [0.337809, 0.053504, -0.939693]}
      - {name: coil3, center: [-0.020962, -0.132350, 0.185000], axis: [0.053504, 0.337809, -0.939693]}
      - {name: coil4, center: [0.119395, -0.060835, 0.185000], axis: [-0.304742, 0.155274, -0.939693]}
      - {name: coil5, center: [0.020962, 0.132350, -0.185000], axis: [-0.053504, -0.337809, -0.939693]}
      - {name: coil6, center: [-0.119395, 0.060835, -0.185000], axis: [0.304742, -0.155274, -0.939693]}
      - {name: coil7, center: [-0.094752, -0.094752, -0.185000], axis: [0.241845, 0.241845, -0.939693]}
      - {name: coil8, center: [0.060835, -0.119395, -0.185000], axis: [-0.155274, 0.304742, -0.939693]}
      - {name: coil9, center: [0.132350, 0.020962, -0.185000], axis: [-0.337809, -0.053504, -0.939693]}
  permanent_magnets:              # the paper rig's SmCo rings (Table 2), opposite polarity
    - {name: pm_top, center: [0, 0, 0.212912313], axis: [0, 0, 1], outer_diameter: 150 mm, inner_diameter: 50 mm,
       thickness: 25 mm, remanence: 1.066 T}
    - {name: pm_bottom, center: [0, 0, -0.212912313], axis: [0, 0, -1], outer_diameter: 150 mm,
       inner_diameter: 50 mm, thickness: 25 mm, remanence: 1.066 T}
  model:                          # the paper's cylinder model (Table 1) and its two NdFeB magnets
    mass: 886.47 g
    inertia: [335569.75 g*mm^2, 1220414.71 g*mm^2, 1189679.71 g*mm^2]
    equilibrium_guess: [0, 0, -0.040]
    magnets:
      - {name: nd_front, center: [0.0275, 0, 0], axis: [0, 0, 1], outer_diameter: 35 mm, thickness: 40 mm,
         remanence: 1.39 T}
      - {name: nd_rear, center: [-0.0275, 0, 0], axis: [0, 0, 1], outer_diameter: 35 mm, thickness: 40 mm,
         remanence: 1.39 T}
