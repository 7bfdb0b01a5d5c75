description: >
  The paper's vehicles 1-4 with the body mass and pitch inertia that reproduce its Table 4:
  m_b = 2.77e4 kg, I_b = 1.67e5 kg·m² for vehicles 1-2 and m_b = 5.0e3 kg, I_b = 4.0e4 kg·m² for
  vehicles 3-4 (Table 3 prints 1.77e4 / 1.47e5 for all; see shared/seed/ERRATA.md). Springs, wheel
  masses and geometry as printed. On the two-span 2 x 20 m bridge of two_span_paper.yaml; all
  four stand at the same place (wheel 1 at 8 m): for `vehicle-frequencies` and `sweep --vehicle`.
bridge:
  spans: [20.0, 20.0]
  flexural_rigidity: 7.8329e10
  mass_per_length: 2.0e4
vehicles:
  - {id: vehicle-1, x: 8.0, wheel_mass_1: 1500.0, wheel_mass_2: 1500.0, body_mass: 27700.0,
     body_pitch_inertia: 167000.0, suspension_stiffness_1: 2.4e7, suspension_stiffness_2: 2.4e7,
     tyre_stiffness_1: 2.4e7, tyre_stiffness_2: 2.4e7, wheelbase: 4.0, cg_fraction: 0.5}
  - {id: vehicle-2, x: 8.0, wheel_mass_1: 1500.0, wheel_mass_2: 1500.0, body_mass: 27700.0,
     body_pitch_inertia: 167000.0, suspension_stiffness_1: 3.55e7, suspension_stiffness_2: 3.55e7,
     tyre_stiffness_1: 3.55e7, tyre_stiffness_2: 3.55e7, wheelbase: 4.0, cg_fraction: 0.5}
  - {id: vehicle-3, x: 8.0, wheel_mass_1: 1500.0, wheel_mass_2: 1500.0, body_mass: 5000.0,
     body_pitch_inertia: 40000.0, suspension_stiffness_1: 1.0e9, suspension_stiffness_2: 1.0e9,
     tyre_stiffness_1: 1.0e9, tyre_stiffness_2: 1.0e9, wheelbase: 4.0, cg_fraction: 0.5}
  - {id: vehicle-4, x: 8.0, wheel_mass_1: 1500.0, wheel_mass_2: 1500.0, body_mass: 5000.0,
     body_pitch_inertia: 40000.0, suspension_stiffness_1: 1.0e8, suspension_stiffness_2: 1.0e8,
     tyre_stiffness_1: 1.0e8, tyre_stiffness_2: 1.0e8, wheelbase: 4.0, cg_fraction: 0.5}
