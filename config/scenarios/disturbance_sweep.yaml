# Task scenario: an input disturbance of the paper's amplitude (0.2275 N) sweeping linearly
# from 1 Hz to 100 Hz over [0.5, 2] s.
plant_sim:
  ros__parameters:
    disturbance:
      sweep: [0.2275, 1.0, 100.0, 0.5, 1.5]
