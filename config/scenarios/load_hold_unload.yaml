# Task scenario (0.6 s run): a press-fit cycle. Rest at 10 mN, load to 80 mN over
# [0.33, 0.38] s, hold until 0.48 s, unload to 10 mN over [0.48, 0.53] s.
force_controller:
  ros__parameters:
    force_setpoint: 0.01
    profile:
      times: [0.0, 0.33, 0.38, 0.48, 0.53]
      forces: [0.01, 0.01, 0.08, 0.08, 0.01]
