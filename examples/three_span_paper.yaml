description: >
  The paper's three-span bridge as inferred in shared/seed/ERRATA.md: 25 + 30 + 25 m with
  sqrt(EI/m) 0.8 % above the two-span value, so that the bare bridge gives 26.77 / 39.24 /
  49.36 rad/s (Table 2). Two vehicles of the paper's Table 3 (as printed) on the side spans.
bridge:
  spans: [25.0, 30.0, 25.0]
  flexural_rigidity: 7.9586e10
  mass_per_length: 2.0e4
vehicles:
  - {id: truck-1, x: 10.5, wheel_mass_1: 1500.0, wheel_mass_2: 1500.0, body_mass: 17700.0,
     body_pitch_inertia: 147000.0, suspension_stiffness_1: 2.4e7, suspension_stiffness_2: 2.4e7,
     tyre_stiffness_1: 2.4e7, tyre_stiffness_2: 2.4e7, wheelbase: 4.0, cg_fraction: 0.5}
  - {id: truck-2, x: 65.5, wheel_mass_1: 1500.0, wheel_mass_2: 1500.0, body_mass: 17700.0,
     body_pitch_inertia: 147000.0, suspension_stiffness_1: 2.4e7, suspension_stiffness_2: 2.4e7,
     tyre_stiffness_1: 2.4e7, tyre_stiffness_2: 2.4e7, wheelbase: 4.0, cg_fraction: 0.5}
