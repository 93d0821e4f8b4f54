# The paper's ideal sensors: exact position and velocity, noise-free force, no delay. Load it
# last (`paper_scenarios --params config/sensors/ideal.yaml`) to reproduce the paper table.
/**:
  ros__parameters:
    estimator:
      kind: measured
plant_sim:
  ros__parameters:
    sensor:
      force_noise: 0.0
      force_bias: 0.0
      force_bandwidth: 0.0
      position_noise: 0.0
      position_resolution: 0.0
      delay: 0
      velocity_measured: true
