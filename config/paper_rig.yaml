# The paper's rig as coils, REP 103 rig frame (x along the model axis and the flow, y left, z up; origin at the
# rig centre, midway between the two large permanent magnets), SI units unless a value carries its unit.
# The paper gives no coordinates: the geometry below was identified from Table 3 with the weight equilibrium at
# z = -40 mm (msbs_core.rig.identify; README "Identification"): coils about (+-95, +-95, +-185) mm with axes -z,
# in two groups of four (coils 0-3 above, 4-7 below), large magnets at +-212.9 mm with opposite polarity, the
# model's two NdFeB magnets 55 mm apart along its axis.
rig:
  name: paper-rig
  gravity: 9.80665
  magnet_model: one_loop          # the paper's Table 2 model; 'stacked' = current sheets (stacked_layers loops)
  stacked_layers: 16
  turns_factor: 1.0
  test_section: {half_width_y: 0.200, half_height_z: 0.165, half_length_x: 0.300}   # 40 cm wide, 33 cm high
  electromagnets:
    radius: 80 mm                 # mean diameter 160 mm (Sec. 3.2)
    turns: 255
    max_current: 20 A             # the amplifiers' limit (Table 3's current step)
    # electrical data (msbs_core.rig.electrical): the winding 140-180 mm diameter x 20 mm (Sec. 3.2) gives
    # L = 14.92 mH; the wire is an ASSUMPTION (the paper states none): 1.2 mm copper, 255 turns fill 92 % of the
    # 400 mm^2 section, R = 1.95 ohm at 20 C, L/R = 7.6 ms.  No supply_voltage: the paper gives no supply limit
    # (set one, e.g. `supply_voltage: 100 V`, to limit the slew by V = L di/dt + R i).
    wire_diameter: 1.2 mm
    wire_material: copper
    winding_width: 20 mm
    winding_height: 20 mm
    coils:
      - {name: coil0, center: [0.095004021, -0.094986773, 0.184812460], axis: [0, 0, -1]}
      - {name: coil1, center: [0.095004021, 0.094986773, 0.184812460], axis: [0, 0, -1]}
      - {name: coil2, center: [-0.095004021, 0.094986773, 0.184812460], axis: [0, 0, -1]}
      - {name: coil3, center: [-0.095004021, -0.094986773, 0.184812460], axis: [0, 0, -1]}
      - {name: coil4, center: [0.094968656, -0.094956558, -0.185089079], axis: [0, 0, -1]}
      - {name: coil5, center: [0.094968656, 0.094956558, -0.185089079], axis: [0, 0, -1]}
      - {name: coil6, center: [-0.094968656, 0.094956558, -0.185089079], axis: [0, 0, -1]}
      - {name: coil7, center: [-0.094968656, -0.094956558, -0.185089079], axis: [0, 0, -1]}
  permanent_magnets:              # SmCo rings, Table 2; opposite polarity (identified)
    - {name: pm_top, center: [0, 0, 0.212912313], axis: [0, 0, 1], outer_diameter: 150 mm, inner_diameter: 50 mm,
       thickness: 25 mm, remanence: 1.066 T}
    - {name: pm_bottom, center: [0, 0, -0.212912313], axis: [0, 0, -1], outer_diameter: 150 mm,
       inner_diameter: 50 mm, thickness: 25 mm, remanence: 1.066 T}
  model:                          # the cylinder model, Table 1; magnets in the body frame (origin at the CoM)
    mass: 886.47 g
    inertia: [335569.75 g*mm^2, 1220414.71 g*mm^2, 1189679.71 g*mm^2]
    equilibrium_guess: [0, 0, -0.040]
    operating_range:              # half-widths about the operating point beyond which the model is lost
      position: [30 mm, 30 mm, 30 mm]
      attitude: [30 deg, 30 deg, 30 deg]
    magnets:                      # NdFeB 35 mm x 40 mm, Br 1.39 T (Sec. 3.1; Table 2's 1.35 T is a misprint)
      - {name: nd_front, center: [0.0275030471, 0, -0.000108924282], axis: [0, 0, 1], outer_diameter: 35 mm,
         thickness: 40 mm, remanence: 1.39 T}
      - {name: nd_rear, center: [-0.0275030471, 0, -0.000108924282], axis: [0, 0, 1], outer_diameter: 35 mm,
         thickness: 40 mm, remanence: 1.39 T}
