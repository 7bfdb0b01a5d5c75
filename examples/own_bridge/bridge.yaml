# Your bridge as a scenario file (bridge-modal solve / modes / identify --scenario).
# Two continuous spans of 35 m, one section throughout. x is measured from the left abutment.
bridge:
  spans: [35.0, 35.0]              # m, left to right (span 0 is the leftmost)
  flexural_rigidity: [6.0e+10]     # N·m², one per span or one for all
  mass_per_length: [1.8e+4]        # kg/m, one per span or one for all
vehicles: []                       # the bare bridge
