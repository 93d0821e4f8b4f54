# Task scenario: the force sensor reads 5 mN too high over [1.3, 1.6] s (a drifting offset).
plant_sim:
  ros__parameters:
    sensor:
      fault: offset
      fault_window: [1.3, 1.6]
      fault_offset: 0.005
