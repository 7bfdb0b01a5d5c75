# modal_monitor for the paper's two-span bridge (2 x 20 m, see shared/seed/ERRATA.md).
# ros2 run bridge_modal modal_monitor --ros-args --params-file config/two_span_paper.yaml
# (relative file names are resolved from the working directory)
/**:                                  # any node name and namespace (-r __ns:=/bridge_a works)
  ros__parameters:
    bridge:
      spans: [20.0, 20.0]                 # m
      flexural_rigidity: [7.8329e+10]     # N·m²
      mass_per_length: [2.0e+4]           # kg/m
    modes: 3
    vehicle_classes_file: config/vehicle_classes.yaml
    default_vehicle_class: car
    max_solve_rate_hz: 20.0
    position_tolerance_m: 0.05
    warn_deviation_percent: 1.0
    error_deviation_percent: 3.0
    measurement_timeout_s: 10.0
