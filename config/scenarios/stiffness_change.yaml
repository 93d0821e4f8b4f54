# Task scenario (0.6 s run): the object stiffens from 2000 to 6000 N/m at 0.33 s and softens to
# 1500 N/m at 0.42 s (a layer is reached, another one gives way); the force is continuous at
# each change (piezo_sim/plant/simulator.py), so the object's rest position moves (toward the tip at the
# softening). Setpoint steps to 80 mN at 0.36 s and to 30 mN at 0.46 s then show each law on an
# object 3 times stiffer and 1.3 times softer than the nominal one. (Softer still, 1000 N/m,
# and 30 mN would need the stage below its -20 V end: no law could reach it.)
plant_sim:
  ros__parameters:
    environment:
      stiffness_times: [0.33, 0.42]
      stiffness_values: [6000.0, 1500.0]
force_controller:
  ros__parameters:
    profile:
      times: [0.0, 0.36, 0.36, 0.46, 0.46]
      forces: [0.05, 0.05, 0.08, 0.08, 0.03]
