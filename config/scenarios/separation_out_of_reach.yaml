# Separation scenario (0.6 s run): the object is knocked 500 um away in 2 ms at 0.32 s, beyond
# the stage's stroke (the amplifier's 120 V end), stays 100 ms out of reach (every law pushes
# the stage to its end: a law must not wind up on the missing force) and comes back over
# 20 ms, meeting the tip at the end of its stroke. Contact supervision on.
plant_sim:
  ros__parameters:
    environment:
      motion_times: [0.32, 0.322, 0.422, 0.442]
      motion_offsets: [0.0, 5.0e-4, 5.0e-4, 0.0]
force_controller:
  ros__parameters:
    contact:
      enabled: true
