# A twin run: the paper's three-span bridge (25 + 30 + 25 m) under two minutes of mixed
# traffic, on a class-B road, with ambient excitation, five accelerometers at 100 Hz, a warm
# afternoon cooling by a few degrees. `bridge-modal simulate examples/twin/three_span.yaml --out out/twin --plot`
description: "three-span bridge, mixed traffic, 2 min (example)"
bridge:
  spans: [25.0, 30.0, 25.0]        # m
  flexural_rigidity: 7.9586e+10    # N·m² at the reference temperature
  mass_per_length: 2.0e+4          # kg/m
vehicle_classes: ../../config/vehicle_classes.yaml
vehicles:
  - {id: truck-1, x: -40.0, speed_m_s: 14.0, class: anchor_truck,
     suspension_damping_1: 2.0e+4, suspension_damping_2: 2.0e+4}
  - {id: van-1, x: 120.0, speed_m_s: -18.0, class: van}
traffic:
  vehicles_per_minute: 4
  classes: {car: 0.7, van: 0.2, anchor_truck: 0.1}
  speed_m_s: [12.0, 25.0]
  directions: both
sensors:
  - {name: a1, x: 8.3}
  - {name: a2, x: 16.7}
  - {name: a3, x: 40.0}
  - {name: a4, x: 62.5}
  - {name: a5, x: 71.0}
duration_s: 120
sample_rate_hz: 100
damping_ratio: 0.015
roughness: B
ambient: default
temperature:
  mean_c: 18.0
  daily_amplitude_c: 6.0
  start_day_of_year: 172.6          # 21 June, 14:24
  reference_c: 15.0
  alpha_per_c: -2.0e-3
noise: {acceleration_m_s2_per_sqrt_hz: 2.0e-5}
seed: 42
