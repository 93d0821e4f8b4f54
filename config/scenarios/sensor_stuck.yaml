# Task scenario: the force sensor freezes at its last reading over [1.3, 1.32] s (a stuck
# amplifier channel), then reads again.
plant_sim:
  ros__parameters:
    sensor:
      fault: stuck
      fault_window: [1.3, 1.32]
