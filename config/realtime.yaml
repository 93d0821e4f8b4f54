# Real-time mode (no lockstep): the plant integrates on a 1 kHz wall-clock timer and the nodes
# act on what arrives. The gains are the 10 kHz defaults scaled to the slower loop: the
# discrete observer and sliding loop need L * dt and (eta1 + eta2 / eps) * dt well below 2.
# Used by `bringup --realtime` and the node benchmark.
/**:
  ros__parameters:
    control_rate: 1000.0
    lockstep: false
disturbance_observer:
  ros__parameters:
    observer_gain: 800.0
force_controller:
  ros__parameters:
    sliding_gain: 600.0
    switching_gain: 0.002
