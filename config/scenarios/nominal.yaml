# Paper scenario "nominal": the model is exact apart from the hysteresis-identification residue,
# no external disturbance (paper Figure 5).
/**:
  ros__parameters: {}
