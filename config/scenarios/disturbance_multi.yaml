# Task scenario (0.6 s run): three input harmonics of 5, 20 and 50 Hz, 0.1 N each.
plant_sim:
  ros__parameters:
    disturbance:
      harmonic_amplitudes: [0.1, 0.1, 0.1]
      harmonic_frequencies: [5.0, 20.0, 50.0]
      harmonic_phases: [0.0, 1.0, 2.0]
