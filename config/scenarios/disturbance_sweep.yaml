# Task scenario (0.6 s run): an input disturbance of the paper's amplitude (0.2275 N) sweeping
# linearly from 1 Hz to 100 Hz over [0.3, 0.6] s.
plant_sim:
  ros__parameters:
    disturbance:
      sweep: [0.2275, 1.0, 100.0, 0.3, 0.3]
