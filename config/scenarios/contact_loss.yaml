# Task scenario: the object is pushed away 30 um in 2 ms at 1.2 s (faster than the tip can
# follow: contact is lost) and comes back over 20 ms from 1.5 s (piezo_sim/disturbances.py).
plant_sim:
  ros__parameters:
    environment:
      motion_times: [1.2, 1.202, 1.5, 1.52]
      motion_offsets: [0.0, 3.0e-5, 3.0e-5, 0.0]
