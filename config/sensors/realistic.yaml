# A realistic P-615-class stage behind a digital controller: position from a capacitive
# sensor (noise, 20-bit resolution over the stroke), force from a 0.5 N strain-gauge sensor
# sampled at 10 kHz, no velocity sensor. These are the defaults of piezo_sim/plant/params.py
# written out (test_sensors.py checks that they agree); the estimator reconstructs the velocity.
/**:
  ros__parameters:
    estimator:
      kind: kalman
      position_noise: 5.0e-10
      force_noise: 1.0e-05
      disturbance_rate: 1.0
      bandwidth: 2000.0
plant_sim:
  ros__parameters:
    sensor:
      force_noise: 1.0e-05
      force_bias: 0.0
      force_bandwidth: 0.0
      position_noise: 5.0e-10
      position_resolution: 4.0e-10
      delay: 0
      velocity_measured: false
