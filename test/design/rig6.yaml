# 6 coils on two rings (3 above, 3 below, 90 deg apart), axes tilted 35 deg tangentially; the paper's magnets
# Test data for the any-rig tests (test/design); SI unless a value carries its unit.
rig:
  name: rig6
  test_section: {half_width_y: 0.200, half_height_z: 0.165, half_length_x: 0.300}
  electromagnets:
    radius: 80 mm
    turns: 255
    max_current: 40 A             # 20 A saturates it while holding (~35 % of the periods) and a 1 deg yaw step turns it over
    wire_diameter: 1.2 mm
    wire_material: copper
    winding_width: 20 mm
    winding_height: 20 mm
    coils:
      - {name: coil0, center: [0.094752, 0.094752, 0.185000], axis: [0.405580, -0.405580, -0.819152]}
      - {name: coil1, center: [-0.129434, 0.034682, 0.185000], axis: [0.148453, 0.554032, -0.819152]}
      - {name: coil2, center: [0.034682, -0.129434, 0.185000], axis: [-0.554032, -0.148453, -0.819152]}
      - {name: coil3, center: [-0.094752, 0.094752, -0.185000], axis: [0.405580, 0.405580, -0.819152]}
      - {name: coil4, center: [-0.034682, -0.129434, -0.185000], axis: [-0.554032, 0.148453, -0.819152]}
      - {name: coil5, center: [0.129434, 0.034682, -0.185000], axis: [0.148453, -0.554032, -0.819152]}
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
