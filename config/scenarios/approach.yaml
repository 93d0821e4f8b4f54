# Task scenario (0.6 s run): approach from 20 um at contact.approach_speed (2 mm/s), contact
# detected at contact.detect_force (5 mN), bumpless hand-over to the force law. Retract and a
# new approach are commands (the controller's ~/retract and ~/approach services).
force_controller:
  ros__parameters:
    contact:
      enabled: true
