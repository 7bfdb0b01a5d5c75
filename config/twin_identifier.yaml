# modal_identifier for the twin bags 4 and 5 (four accelerometers at 60 Hz on 25 + 30 + 25 m).
# ros2 run bridge_modal modal_identifier --ros-args --params-file config/twin_identifier.yaml
/**:
  ros__parameters:
    sensors: [a1, a2, a3, a4]
    sensor_positions_m: [12.5, 33.0, 47.0, 67.5]
    sample_rate_hz: 60.0
    window_s: 120.0                  # s; a field installation would use 600 or more
    window_overlap: 0.5
    f_min_hz: 2.0
    f_max_hz: 24.0
    max_order: 60
    silence_timeout_s: 10.0
    # The bridge (as the monitor's config gives it): the identification is model-guided and
    # each mode names its bare-mode counterpart. Leave these out for a model-free identifier.
    bridge:
      spans: [25.0, 30.0, 25.0]            # m
      flexural_rigidity: [7.9586e+10]      # N·m²
      mass_per_length: [2.0e+4]            # kg/m
    modes: 5
    # Identify each window from the moments the deck was empty (traffic/vehicle_positions):
    # it removes the traffic's blur (docs/oma.md). The default with a bridge; false: whole
    # windows.
    traffic_aware: true
