# Real-time mode (no lockstep): the plant integrates on a 1 kHz wall-clock timer and the nodes
# act on what arrives, so a command computed from sample k is applied from k+1 on: one period
# of transport delay. Used by `bringup --realtime` and benchmarks/bench_nodes.py.
#
# The paper's continuous form is unstable here (its sampled k x cancellation diverges for
# omega_n dt = 2.2 at 1 kHz, and the delay adds to it). The discrete, delay-aware form (mode
# proposed_discrete with observer_form zoh, DEVELOPERS.md, gains of
# piezo_sim.runner.discrete_overrides(1000)) is stable offline with one period of delay, but
# through the nodes a quarter of the answers come later than one period and it trips the force
# limit within a second (README, "Known limits"). So this file runs the PI baseline, with the
# gains `tune(rate=1000, delay=1)` (piezo_sim/tuning.py) finds; the discrete form is one
# parameter away (`mode: proposed_discrete`) and its observer and gains are set below.
/**:
  ros__parameters:
    control_rate: 1000.0
    lockstep: false
    transport_delay: 1
disturbance_observer:
  ros__parameters:
    observer_form: zoh
    observer_gain: 10000.0
force_controller:
  ros__parameters:
    mode: pi
    desired_damping: 100.0
    sliding_gain: 900.0
    switching_gain: 0.0
    adrc:  # the 10 kHz gains of adrc_tuned.yaml are invalid at 1 kHz (omega_c dt < 1)
      controller_bandwidth: 200.0
      observer_bandwidth: 1000.0
    pi:
      proportional_gain: 0.1134194403502757
      integral_gain: 8816.830667755708
      antiwindup_gain: 500.0
