# Written by `tune_2dof` (piezo_sim/studies/tune_2dof.py): proposed_2dof bandwidths
# from a grid search on a 50 -> 70 mN step on objects of 1000, 2000 and 4000 N/m
# minimising the summed IAE with overshoot <= 2 % of the step and a 20 Hz disturbance
# RMS error not above the paper law's. Do not edit by hand; re-run `tune_2dof`
# instead.
# IAE 5.609e-05 N s, overshoot 0.0803 mN, 20 Hz RMS 0.02704 mN (paper law 0.03444 mN)
force_controller:
  ros__parameters:
    proposed_2dof:
      bandwidth: 153.76456101806878
      prefilter_bandwidth: 325.1724563121182
