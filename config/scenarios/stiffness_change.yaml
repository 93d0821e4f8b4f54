# Task scenario (0.6 s run): the object stiffens from 2000 to 6000 N/m at 0.33 s and softens to
# 1000 N/m at 0.42 s (a layer is reached, another one gives way); the force is continuous at
# each change (piezo_sim/plant.py). Setpoint steps to 80 mN at 0.36 s and to 30 mN at 0.46 s
# then show each law on an object 3 times stiffer and 2 times softer than the nominal one.
plant_sim:
  ros__parameters:
    environment:
      stiffness_times: [0.33, 0.42]
      stiffness_values: [6000.0, 1000.0]
force_controller:
  ros__parameters:
    profile:
      times: [0.0, 0.36, 0.36, 0.46, 0.46]
      forces: [0.05, 0.05, 0.08, 0.08, 0.03]
