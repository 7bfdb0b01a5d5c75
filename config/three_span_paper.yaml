# modal_monitor for the paper's three-span bridge (25 + 30 + 25 m, see shared/seed/ERRATA.md).
# ros2 run bridge_modal modal_monitor --ros-args --params-file config/three_span_paper.yaml
/**:                                  # any node name and namespace (-r __ns:=/bridge_a works)
  ros__parameters:
    bridge:
      spans: [25.0, 30.0, 25.0]           # m
      flexural_rigidity: [7.9586e+10]     # N·m²
      mass_per_length: [2.0e+4]           # kg/m
    modes: 5
    vehicle_classes_file: config/vehicle_classes.yaml
    default_vehicle_class: car
    max_solve_rate_hz: 20.0
    position_tolerance_m: 0.05
    warn_deviation_percent: 0.5         # traffic-compensated: tight thresholds are usable
    error_deviation_percent: 1.0
    measurement_timeout_s: 10.0
