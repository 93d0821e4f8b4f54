# Task scenario: setpoint ramps. F_d = 50 mN, a ramp to 100 mN over [1.2, 1.3] s (0.5 N/s),
# held, and a ramp down to 30 mN over [1.6, 1.7] s.
force_controller:
  ros__parameters:
    profile:
      times: [0.0, 1.2, 1.3, 1.6, 1.7]
      forces: [0.05, 0.05, 0.1, 0.1, 0.03]
