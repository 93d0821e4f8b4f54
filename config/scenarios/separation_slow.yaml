# Separation scenario (0.6 s run): the object recedes 30 um over 20 ms from 0.32 s (1.5 mm/s:
# a law that follows keeps the contact), stays 50 ms and comes back over 20 ms. Slow
# separation; contact supervision on.
plant_sim:
  ros__parameters:
    environment:
      motion_times: [0.32, 0.34, 0.39, 0.41]
      motion_offsets: [0.0, 3.0e-5, 3.0e-5, 0.0]
force_controller:
  ros__parameters:
    contact:
      enabled: true
