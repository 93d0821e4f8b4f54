"""
The hardware side of the control package: stage drivers and the bridge loop's pure logic.

``driver`` defines the one interface every stage driver implements and the registry that
picks one by name (a driver of another package, the simulator's ``sim``, is an entry point);
``pi_gcs`` talks to a PI GCS controller through ``pipython``; ``rdt`` and ``netft`` read an
ATI Net F/T-compatible RDT UDP stream; ``loop`` holds the ROS-free bridge logic (command
gate, watchdog, deadline and latency accounting) that the ``stage_bridge`` node wraps.
"""
