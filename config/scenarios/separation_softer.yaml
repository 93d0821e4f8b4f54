# Separation scenario (0.6 s run): the object is knocked 30 um away in 0.5 ms at 0.32 s and is
# 0.3 times as stiff (600 N/m) when the tip meets it again; it comes back after 100 ms over
# 10 ms. Contact supervision on.
plant_sim:
  ros__parameters:
    environment:
      motion_times: [0.32, 0.3205, 0.4205, 0.4305]
      motion_offsets: [0.0, 3.0e-5, 3.0e-5, 0.0]
      stiffness_times: [0.3203]
      stiffness_values: [600.0]
force_controller:
  ros__parameters:
    contact:
      enabled: true
