# Task scenario: setpoint steps. F_d = 50 mN, a step to 80 mN at 1.2 s and to 30 mN at 1.6 s
# (profile.* of force_controller, piezo_force_control/profiles.py).
force_controller:
  ros__parameters:
    profile:
      times: [0.0, 1.2, 1.2, 1.6, 1.6]
      forces: [0.05, 0.05, 0.08, 0.08, 0.03]
