description: >
  The paper's two-span bridge as inferred in shared/seed/ERRATA.md: 2 x 20 m, sqrt(EI/m) chosen
  so that the bare first frequency is 48.83 rad/s (m = 2.0e4 kg/m is an assumption; the paper's
  cross-section did not survive). One vehicle with the parameters that reproduce the paper's
  Table 4 (m_b = 2.77e4 kg, I_b = 1.67e5 kg·m², not Table 3's 1.77e4 / 1.47e5), wheel 1 at 8 m.
bridge:
  spans: [20.0, 20.0]
  flexural_rigidity: 7.8329e10
  mass_per_length: 2.0e4
vehicles:
  - {id: vehicle-1, x: 8.0, wheel_mass_1: 1500.0, wheel_mass_2: 1500.0, body_mass: 27700.0,
     body_pitch_inertia: 167000.0, suspension_stiffness_1: 2.4e7, suspension_stiffness_2: 2.4e7,
     tyre_stiffness_1: 2.4e7, tyre_stiffness_2: 2.4e7, wheelbase: 4.0, cg_fraction: 0.5}
