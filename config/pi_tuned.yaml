# Written by `tune_pi` (piezo_sim/studies/tuning.py): PI baseline gains from a grid
# search on the nominal scenario minimising IAE with overshoot <= 5 %, gain margin
# >= 6 dB and phase margin >= 45 deg. Do not edit by hand; re-run `tune_pi` instead.
# gain margin 20.05, phase margin 45.4 deg, IAE 0.0002058 N s, overshoot 0.00 %
force_controller:
  ros__parameters:
    pi:
      proportional_gain: 29.42727176209282
      integral_gain: 22067.340690845896
      antiwindup_gain: 749.8942093324557
