# Task scenario: a press-fit cycle. Rest at 10 mN, load to 80 mN over [1.1, 1.2] s, hold until
# 1.6 s, unload to 10 mN over [1.6, 1.7] s.
force_controller:
  ros__parameters:
    force_setpoint: 0.01
    profile:
      times: [0.0, 1.1, 1.2, 1.6, 1.7]
      forces: [0.01, 0.01, 0.08, 0.08, 0.01]
