# Both nodes' parameters in one --params-file (the /** section serves every node):
#   ros2 run bridge_modal modal_monitor    --ros-args --params-file examples/own_bridge/monitor.yaml
#   ros2 run bridge_modal modal_identifier --ros-args --params-file examples/own_bridge/monitor.yaml
# and offline: bridge-modal monitor BAG --config examples/own_bridge/monitor.yaml --out DIR
/**:
  ros__parameters:
    bridge:
      spans: [35.0, 35.0]                 # m
      flexural_rigidity: [6.0e+10]        # N·m²
      mass_per_length: [1.8e+4]           # kg/m
    modes: 4                              # bare modes predicted, identified and judged
    vehicle_classes_file: config/vehicle_classes.yaml
    default_vehicle_class: car
    warn_deviation_percent: 1.0
    error_deviation_percent: 3.0
    # the identifier's own
    sensors: [s1, s2, s3, s4]
    sensor_positions_m: [12.0, 30.0, 44.0, 61.0]   # m from the left abutment
    sample_rate_hz: 50.0
    window_s: 300.0
    window_overlap: 0.5
