# Task scenario: the object is knocked away 100 um in 0.5 ms at 1.2 s (200 mm/s, faster than the
# tip follows: contact is lost), and pushed back over 100 ms from 1.5 s (piezo_sim/disturbances.py).
# Contact supervision on: the loss is detected and the tip re-approaches at the limited speed.
plant_sim:
  ros__parameters:
    environment:
      motion_times: [1.2, 1.2005, 1.5, 1.6]
      motion_offsets: [0.0, 1.0e-4, 1.0e-4, 0.0]
force_controller:
  ros__parameters:
    contact:
      enabled: true
