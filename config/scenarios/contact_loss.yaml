# Task scenario (0.6 s run): the object is knocked away 100 um in 0.5 ms at 0.32 s (200 mm/s,
# faster than the tip follows: contact is lost) and pushed back over [0.45, 0.55] s
# (piezo_sim/plant/disturbances.py). Contact supervision on: the loss is detected and the tip
# re-approaches at contact.approach_speed instead of hitting the object at full speed.
plant_sim:
  ros__parameters:
    environment:
      motion_times: [0.32, 0.3205, 0.45, 0.55]
      motion_offsets: [0.0, 1.0e-4, 1.0e-4, 0.0]
force_controller:
  ros__parameters:
    contact:
      enabled: true
