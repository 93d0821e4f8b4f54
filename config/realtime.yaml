# Real-time mode (no lockstep): the plant integrates on a 1 kHz wall-clock timer and the nodes
# act on what arrives. Used by `bringup --realtime` and benchmarks/bench_nodes.py.
#
# At 1 kHz the proposed controller is unstable on this stage: its model-based terms cancel a
# 356 Hz resonance that a 1 kHz zero-order hold cannot (Nyquist 500 Hz); the control-rate
# sweep of the report shows it needs 2 kHz or more. So this file runs the PI baseline, with the
# gains `tune` (piezo_sim/tuning.py) finds at 1 kHz; the observer still runs, with its gain
# scaled to the rate (L dt = 0.8), so d_hat can be watched.
/**:
  ros__parameters:
    control_rate: 1000.0
    lockstep: false
disturbance_observer:
  ros__parameters:
    observer_gain: 800.0
force_controller:
  ros__parameters:
    mode: pi
    sliding_gain: 600.0
    switching_gain: 0.002
    adrc:  # the 10 kHz gains of adrc_tuned.yaml are invalid at 1 kHz (omega_c dt < 1)
      controller_bandwidth: 200.0
      observer_bandwidth: 1000.0
    pi:
      proportional_gain: 1.15
      integral_gain: 4140.0
      antiwindup_gain: 500.0
