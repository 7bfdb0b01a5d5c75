description: >
  The paper's vehicles 1-4 with the Table 3 values as printed (m_b = 1.77e4 kg, I_b = 1.47e5
  kg·m² for all four), on the two-span 2 x 20 m bridge of two_span_paper.yaml. These values do not
  give the paper's Table 4 (see shared/seed/ERRATA.md); paper_vehicles_table4.yaml does. All four
  stand at the same place (wheel 1 at 8 m): the file is meant for `vehicle-frequencies` and for
  `sweep --vehicle`, which moves one of them at a time with the others removed.
bridge:
  spans: [20.0, 20.0]
  flexural_rigidity: 7.8329e10
  mass_per_length: 2.0e4
vehicles:
  - {id: vehicle-1, x: 8.0, wheel_mass_1: 1500.0, wheel_mass_2: 1500.0, body_mass: 17700.0,
     body_pitch_inertia: 147000.0, suspension_stiffness_1: 2.4e7, suspension_stiffness_2: 2.4e7,
     tyre_stiffness_1: 2.4e7, tyre_stiffness_2: 2.4e7, wheelbase: 4.0, cg_fraction: 0.5}
  - {id: vehicle-2, x: 8.0, wheel_mass_1: 1500.0, wheel_mass_2: 1500.0, body_mass: 17700.0,
     body_pitch_inertia: 147000.0, suspension_stiffness_1: 3.55e7, suspension_stiffness_2: 3.55e7,
     tyre_stiffness_1: 3.55e7, tyre_stiffness_2: 3.55e7, wheelbase: 4.0, cg_fraction: 0.5}
  - {id: vehicle-3, x: 8.0, wheel_mass_1: 1500.0, wheel_mass_2: 1500.0, body_mass: 17700.0,
     body_pitch_inertia: 147000.0, suspension_stiffness_1: 1.0e9, suspension_stiffness_2: 1.0e9,
     tyre_stiffness_1: 1.0e9, tyre_stiffness_2: 1.0e9, wheelbase: 4.0, cg_fraction: 0.5}
  - {id: vehicle-4, x: 8.0, wheel_mass_1: 1500.0, wheel_mass_2: 1500.0, body_mass: 17700.0,
     body_pitch_inertia: 147000.0, suspension_stiffness_1: 1.0e8, suspension_stiffness_2: 1.0e8,
     tyre_stiffness_1: 1.0e8, tyre_stiffness_2: 1.0e8, wheelbase: 4.0, cg_fraction: 0.5}
