# Task scenario (0.6 s run): input force steps: +0.1 N from 0.35 s, -0.05 N from 0.45 s.
plant_sim:
  ros__parameters:
    disturbance:
      step_times: [0.35, 0.45]
      step_values: [0.1, -0.05]
