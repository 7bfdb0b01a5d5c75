# Named half-car parameter sets (SI units; keys as in scenario files). Used by the node's
# `vehicle_classes_file` parameter and by the benchmarks. The figures are typical of the class,
# not of any make; "paper_truck" is the paper's vehicle 1 with the parameters that reproduce its
# Table 4, "anchor_truck" the half-car of shared/reference/validation-anchors.md.
car:
  wheel_mass_1: 45.0
  wheel_mass_2: 45.0
  body_mass: 1400.0
  body_pitch_inertia: 2000.0
  suspension_stiffness_1: 2.5e4
  suspension_stiffness_2: 2.5e4
  tyre_stiffness_1: 2.0e5
  tyre_stiffness_2: 2.0e5
  wheelbase: 2.7
  cg_fraction: 0.45
van:
  wheel_mass_1: 110.0
  wheel_mass_2: 130.0
  body_mass: 3300.0
  body_pitch_inertia: 6500.0
  suspension_stiffness_1: 8.0e4
  suspension_stiffness_2: 1.1e5
  tyre_stiffness_1: 6.0e5
  tyre_stiffness_2: 6.0e5
  wheelbase: 3.6
  cg_fraction: 0.5
anchor_truck:
  wheel_mass_1: 1000.0
  wheel_mass_2: 1000.0
  body_mass: 20000.0
  body_pitch_inertia: 100000.0
  suspension_stiffness_1: 1.0e6
  suspension_stiffness_2: 1.0e6
  tyre_stiffness_1: 3.5e6
  tyre_stiffness_2: 3.5e6
  wheelbase: 5.0
  cg_fraction: 0.5
paper_truck:
  wheel_mass_1: 1500.0
  wheel_mass_2: 1500.0
  body_mass: 27700.0
  body_pitch_inertia: 167000.0
  suspension_stiffness_1: 2.4e7
  suspension_stiffness_2: 2.4e7
  tyre_stiffness_1: 2.4e7
  tyre_stiffness_2: 2.4e7
  wheelbase: 4.0
  cg_fraction: 0.5
