# Task scenario (0.6 s run): the force sensor freezes at its last reading over [0.35, 0.37] s
# while a 20 Hz disturbance acts (a stuck amplifier channel), then reads again.
plant_sim:
  ros__parameters:
    disturbance:
      frequency: 20.0
      relative_amplitude: 0.05
    sensor:
      fault: stuck
      fault_window: [0.35, 0.37]
