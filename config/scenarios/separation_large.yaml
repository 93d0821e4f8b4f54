# Separation scenario (0.6 s run): the object is knocked 100 um away in 1 ms at 0.32 s, stays
# 150 ms and comes back over 50 ms. Large gap; contact supervision on.
plant_sim:
  ros__parameters:
    environment:
      motion_times: [0.32, 0.321, 0.471, 0.521]
      motion_offsets: [0.0, 1.0e-4, 1.0e-4, 0.0]
force_controller:
  ros__parameters:
    contact:
      enabled: true
