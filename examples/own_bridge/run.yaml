# A twin run of the bridge: 30 minutes of flowing traffic, four accelerometers at 50 Hz, and
# from 20 min on the right span (span 1, 0-based) 5 % softer over 10…20 m of that span.
#   bridge-modal simulate examples/own_bridge/run.yaml --out out/own_bridge
description: "2 x 35 m, 5 vehicles a minute, span 1 damaged from 1200 s"
bridge:
  spans: [35.0, 35.0]
  flexural_rigidity: 6.0e+10
  mass_per_length: 1.8e+4
vehicle_classes: ../../config/vehicle_classes.yaml   # relative to this file
traffic:
  vehicles_per_minute: 5
  classes: {car: 0.7, van: 0.2, anchor_truck: 0.1}
  speed_m_s: [12.0, 25.0]
  directions: both
sensors:                                  # x: m from the left abutment
  - {name: s1, x: 12.0}
  - {name: s2, x: 30.0}
  - {name: s3, x: 44.0}
  - {name: s4, x: 61.0}
duration_s: 1800
sample_rate_hz: 50
damping_ratio: 0.015
roughness: B
ambient: default
temperature: 12.0                         # °C, constant
noise: {acceleration_m_s2_per_sqrt_hz: 2.0e-5}
seed: 35
damage:                                   # span: 0-based; from_m/to_m: m from that span's
  - {span: 1, from_m: 10.0, to_m: 20.0, loss: 0.05, start_s: 1200.0}   # left support; a step
