# Written by `identify_hysteresis` (piezo_sim/identify.py) from a simulated decaying-sine
# sweep of the stage; do not edit by hand. Fit on the sweep: RMS 0.058 %,
# max 0.227 % of the 438.2 um stroke, 8 operators.
# plant_sim gets the same model only to compute its ground-truth disturbance.
force_controller:
  ros__parameters:
    hysteresis:
      thresholds: &id001 [0.0, 8.401539979261381, 16.803079958522762, 25.204619937784145,
        33.606159917045524, 42.0076998963069, 50.40923987556829, 58.81077985482967]
      weights: &id002 [2.1271079056232313e-06, 5.246511278785915e-07, 2.978394824792999e-07,
        2.669550056817056e-07, 1.3743979977369604e-07, 1.3904678798273904e-07, 8.10808046236368e-08,
        8.523002562507379e-08]
      offset: 6.504107327202834e-05
      envelope_rate: 0.0050047777144665954
      envelope_center: 44.860743059908785
plant_sim:
  ros__parameters:
    reference_hysteresis:
      thresholds: *id001
      weights: *id002
      offset: 6.504107327202834e-05
      envelope_rate: 0.0050047777144665954
      envelope_center: 44.860743059908785
