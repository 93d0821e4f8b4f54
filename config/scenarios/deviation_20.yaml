# Paper scenario: identified parameters deviate by 20 % from the real stage (paper Figures 6-7).
# The simulated stage is 20 % heavier, more damped and stiffer than the controller's model.
plant_sim:
  ros__parameters:
    deviation:
      mass: 0.2
      damping: 0.2
      stiffness: 0.2
