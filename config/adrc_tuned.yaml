# Written by `tune_adrc` (piezo_sim/studies/tuning_adrc.py): LADRC baseline gains
# from a grid search on the nominal scenario minimising IAE with overshoot <= 5 %,
# gain margin >= 6 dB and phase margin >= 45 deg (the criteria of tune_pi). Do not
# edit by hand; re-run `tune_adrc` instead.
# gain margin 2.01, phase margin 71.7 deg, IAE 0.0001687 N s, overshoot 0.00 %
force_controller:
  ros__parameters:
    adrc:
      controller_bandwidth: 3598.7864144382356
      observer_bandwidth: 17993.93207219118
      input_gain: 1668100.537200059
