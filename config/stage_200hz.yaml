# A 200 Hz loop through stage_bridge for a shared, loaded machine (loaded after realtime.yaml
# by the tests and the main job's emulator leg: `bringup --stage emulator --params
# config/stage_200hz.yaml`). On 2 shared cores the bridge does not sustain 1 kHz through the
# emulator (a GCS exchange per period, five Python processes; docs/stage.md).
# PI gains: `tune(rate=200, delay=4)` (piezo_sim/studies/tuning.py; four periods = 20 ms of latency
# budget), antiwindup `antiwindup_gain(kp, ki, 200)`. Watchdogs: one second in the controller
# (200 periods) and 0.5 s in the bridge, so a scheduling stall of the machine does not latch.
# The discrete form's gains are piezo_sim.offline.runner.discrete_overrides(200).
/**:
  ros__parameters:
    control_rate: 200.0
disturbance_observer:
  ros__parameters:
    observer_gain: 2000.0
force_controller:
  ros__parameters:
    watchdog_periods: 200
    sliding_gain: 180.0
    adrc:  # omega_c dt < 1 at 200 Hz
      controller_bandwidth: 40.0
      observer_bandwidth: 200.0
    pi:
      proportional_gain: 21.287516617963725
      integral_gain: 1567.8788438269703
      antiwindup_gain: 73.6525012271228
stage_bridge:
  ros__parameters:
    command_timeout: 0.5
