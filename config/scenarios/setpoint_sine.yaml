# Task scenario: a sinusoidal load, F_d = 50 mN + 20 mN sin(2 pi 5 Hz t).
force_controller:
  ros__parameters:
    profile:
      sine_amplitude: 0.02
      sine_frequency: 5.0
