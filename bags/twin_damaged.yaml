# Bag 5 (`make bags`): bag 4 with damage: the middle span loses 4 % of its EI between 120 s
# and 180 s, then stays so. Same traffic, road, ambient and noise as bag 4 (same seed).
description: "bag 5: the same traffic, the middle span losing 4 % of its EI between 120 s and 180 s (simulated by the twin)"
bridge:
  spans: [25.0, 30.0, 25.0]
  flexural_rigidity: 7.9586e+10
  mass_per_length: 2.0e+4
vehicle_classes: ../config/vehicle_classes.yaml
traffic:
  vehicles_per_minute: 4
  classes: {car: 0.6, van: 0.2, anchor_truck: 0.15, paper_truck: 0.05}
  speed_m_s: [12.0, 25.0]
  directions: both
sensors:
  - {name: a1, x: 12.5}
  - {name: a2, x: 33.0}
  - {name: a3, x: 47.0}
  - {name: a4, x: 67.5}
duration_s: 480
sample_rate_hz: 60
damping_ratio: 0.015
roughness: B
ambient: default
temperature:
  series: {t_s: [0, 480], temperature_c: [12.0, 11.2]}
  reference_c: 15.0
  alpha_per_c: -2.0e-3
noise: {acceleration_m_s2_per_sqrt_hz: 2.0e-5}
seed: 2026
damage:
  - {span: 1, loss: 0.04, start_s: 120.0, end_s: 180.0}
