# Task scenario: the object stiffens from 2000 to 6000 N/m at 1.3 s and softens to 1000 N/m at
# 1.6 s (a layer breaks, another one is reached).
plant_sim:
  ros__parameters:
    environment:
      stiffness_times: [1.3, 1.6]
      stiffness_values: [6000.0, 1000.0]
