"""
Robust external force control for piezoelectric micro-positioners.

The ROS-free core (numpy and scipy) is in the subpackages by role: :mod:`.laws`,
:mod:`.estimation`, :mod:`.loop`, :mod:`.supervision`, :mod:`.hysteresis`, with the model in
:mod:`.model` and :mod:`.zoh`; :mod:`.nodes` holds the thin rclpy adapters around it
(docs/architecture.md has the picture of the layers).
"""

__version__ = '0.1.0'
