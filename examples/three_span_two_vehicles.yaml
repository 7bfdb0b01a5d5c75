description: >
  Validation benchmark (shared/reference/validation-anchors.md, section 3): spans 30 + 40 + 30 m,
  EI = 1.0e11 N·m², m = 1.0e4 kg/m, two identical half-cars, A with wheel 1 at 12.5 m and B at
  47.5 m. The lowest 16 frequencies are 1.391021, 1.396752, 1.564181, 1.564231, 4.124688, … Hz.
bridge:
  spans: [30.0, 40.0, 30.0]
  flexural_rigidity: 1.0e11
  mass_per_length: 1.0e4
vehicles:
  - {id: A, x: 12.5, wheel_mass_1: 1000.0, wheel_mass_2: 1000.0, body_mass: 20000.0,
     body_pitch_inertia: 100000.0, suspension_stiffness_1: 1.0e6, suspension_stiffness_2: 1.0e6,
     tyre_stiffness_1: 3.5e6, tyre_stiffness_2: 3.5e6, wheelbase: 5.0, cg_fraction: 0.5}
  - {id: B, x: 47.5, wheel_mass_1: 1000.0, wheel_mass_2: 1000.0, body_mass: 20000.0,
     body_pitch_inertia: 100000.0, suspension_stiffness_1: 1.0e6, suspension_stiffness_2: 1.0e6,
     tyre_stiffness_1: 3.5e6, tyre_stiffness_2: 3.5e6, wheelbase: 5.0, cg_fraction: 0.5}
