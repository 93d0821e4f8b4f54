# Task scenario: approach from 20 um at contact.approach_speed (2 mm/s), contact detected at
# contact.detect_force (5 mN), hand-over to the force law; retract is a service of the node.
force_controller:
  ros__parameters:
    contact:
      enabled: true
