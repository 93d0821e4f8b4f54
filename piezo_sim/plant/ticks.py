"""
The real-time plant's clock: the whole periods between two ticks (ROS-free).

Shared by the node (``plant_sim``) and the offline twin.
"""

MAX_CATCH_UP = 1000
"""Most periods a real-time tick integrates at once (after a stall of the process)."""


def periods_between(first_ns: int, second_ns: int, period_ns: int) -> int:
    """
    Return the whole control periods (>= 1) between two ticks stamped in ns.

    A real-time stage moves for the time that passed; the simulated one integrates that many
    periods with the voltage held, rounded as the loops' ZOH designs round a stamp difference
    (:func:`piezo_force_control.zoh.whole_periods`), at most :data:`MAX_CATCH_UP`.
    """
    return int(min(MAX_CATCH_UP, max(1, round((second_ns - first_ns) / period_ns))))
