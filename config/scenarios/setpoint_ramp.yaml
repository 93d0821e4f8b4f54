# Task scenario (0.6 s run): F_d = 50 mN, a ramp to 100 mN over [0.35, 0.4] s (1 N/s), held,
# and a ramp down to 30 mN over [0.45, 0.52] s.
force_controller:
  ros__parameters:
    profile:
      times: [0.0, 0.35, 0.4, 0.45, 0.52]
      forces: [0.05, 0.05, 0.1, 0.1, 0.03]
