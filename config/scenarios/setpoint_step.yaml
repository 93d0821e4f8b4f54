# Task scenario (0.6 s run, window [0.3, 0.6) s): F_d = 50 mN, a step to 80 mN at 0.35 s and
# to 30 mN at 0.45 s (profile.* of force_controller, piezo_force_control/loop/profiles.py).
force_controller:
  ros__parameters:
    profile:
      times: [0.0, 0.35, 0.35, 0.45, 0.45]
      forces: [0.05, 0.05, 0.08, 0.08, 0.03]
