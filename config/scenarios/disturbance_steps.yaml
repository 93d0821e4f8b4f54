# Task scenario: input force steps of +0.1 N at 1.2 s and back to -0.05 N at 1.6 s.
plant_sim:
  ros__parameters:
    disturbance:
      step_times: [1.2, 1.6]
      step_values: [0.1, -0.05]
