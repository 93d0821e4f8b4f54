"""
The parts of ``bag_recorder`` (:mod:`piezo_force_control.nodes.recorder_node`).

* :mod:`.selection`: the recorded topics from parameter ``topics`` (names, types, stamp rule).
* :mod:`.stamping`: time references, the stamp of each message, ``recorder/recorded_time``.
* :mod:`.qos`: rosbags ``Qos`` of an rclpy profile or of a system topic (also used by
  :mod:`piezo_force_control.evaluation.bag`).
* :mod:`.storage`: what the recorder needs of the rosbags ``Writer``, in one adapter.
* :mod:`.writer`: the thread that stamps, orders and writes the messages.
* :mod:`.executor`: the executor that takes the recorded subscriptions' messages fast (rclpy).

All but :mod:`.executor` are ROS-free.
"""
