# Task scenario (0.6 s run): the force sensor reads 5 mN too high over [0.35, 0.5] s (a
# drifting offset): every controller then holds 5 mN too little on the object.
plant_sim:
  ros__parameters:
    sensor:
      fault: offset
      fault_window: [0.35, 0.5]
      fault_offset: 0.005
