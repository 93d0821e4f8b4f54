# Paper scenario: harmonic disturbance of 20 Hz added to the actuator input, amplitude 5 % of
# the steady control input that holds the 50 mN setpoint (paper Figures 8-12).
plant_sim:
  ros__parameters:
    disturbance:
      frequency: 20.0
      relative_amplitude: 0.05
      reference_force: 0.05
