# Real-time mode (no lockstep): the plant integrates on a 1 kHz wall-clock timer and the nodes
# act on what arrives. Used by `bringup --realtime` and benchmarks/bench_nodes.py.
#
# transport_delay 1: the plant (and stage_bridge, which has the same parameter) applies over
# each period the command answering the sample read one period before, found by its stamp
# (piezo_force_control/loop/delayed_command.py); an answer that is not in by then is a miss: the
# last command is held, counted, and the plant reports in joint_states' effort what it applies,
# so the estimator, the observer and the law know a held command. The delay the offline runner
# models (`transport_delay`) is then what the nodes do, except for the misses.
#
# Why 1 kHz and one period: the node loop sustains about 900-960 Hz of 1 kHz on two shared
# cores; at 2 kHz half the answers are later than one period, at 500 Hz the discrete form is
# unstable offline with one period of delay. Two periods halve the misses but the discrete
# form's 20 Hz error offline is then no better than PI's (docs/realtime.md).
#
# mode proposed_discrete: the discrete, delay-aware form (DEVELOPERS.md) with the ZOH observer
# and the gains of piezo_sim.offline.runner.discrete_overrides(1000). The PI baseline is one parameter
# away (`mode: pi`, or `bringup --realtime --mode pi`): its gains below are what
# `tune(rate=1000, delay=1)` (piezo_sim/studies/tuning.py) finds.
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
    mode: proposed_discrete
    # The default: an input is stale after no new message for max(100 periods, the
    # watchdog_min_time floor 0.5 s) = 0.5 s, by receipt time. 300 periods were a workaround
    # for the old rule, which aged a sample by its stamp, so late observer terms that kept
    # coming counted as stopped; now lateness is no fault, and the floor, not the period
    # count, is what rides through process stalls (force_limit still latches on its own).
    watchdog_periods: 100
    desired_damping: 100.0
    sliding_gain: 900.0
    switching_gain: 0.0
    # The model check (piezo_force_control/supervision/fallback.py): the discrete form has no margin in a
    # delay it does not know (a sensor a period late trips the force limit; PI holds), so
    # when its disturbance estimate changes by more than 0.5 N RMS per period over 10
    # periods the loop hands over to PI, bumplessly, until mode is set again. On the twin a
    # sound model stays below 0.11 N in every scenario and 0.26 N in a replayed loaded run;
    # a sensor one or two periods late passes 0.5 N about 30 ms after contact, tens of ms
    # before the force limit (DEVELOPERS.md).
    # A late answer (a miss) holds the last command: the stage lacks the change the law had
    # made for that period. With plan_periods each answer also carries the law's own
    # commands for the next periods (topic command_plan), which the stage plays on the
    # misses that follow (DEVELOPERS.md, "The plan"): 4 periods cover nearly every run of
    # random misses; the plan goes out after the command (one more message, four model
    # steps), so it does not make answers later.
    plan_periods: 4
    fallback:
      mode: pi
      threshold: 0.5
      window: 10
    adrc:  # the 10 kHz gains of adrc_tuned.yaml are invalid at 1 kHz (omega_c dt < 1)
      controller_bandwidth: 200.0
      observer_bandwidth: 1000.0
    pi:
      proportional_gain: 0.1134194403502757
      integral_gain: 8816.830667755708
      antiwindup_gain: 500.0
