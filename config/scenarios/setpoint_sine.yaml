# Task scenario (0.6 s run): a sinusoidal load, F_d = 50 mN + 20 mN sin(2 pi 10 Hz t).
force_controller:
  ros__parameters:
    profile:
      sine_amplitude: 0.02
      sine_frequency: 10.0
