# Separation scenario (0.6 s run): the object is knocked 30 um away in 0.5 ms at 0.32 s
# (60 mm/s, faster than any law follows: contact is lost), stays there 50 ms and comes back
# over 10 ms, pushing the tip. Fast separation, small gap; contact supervision on.
plant_sim:
  ros__parameters:
    environment:
      motion_times: [0.32, 0.3205, 0.3705, 0.3805]
      motion_offsets: [0.0, 3.0e-5, 3.0e-5, 0.0]
force_controller:
  ros__parameters:
    contact:
      enabled: true
