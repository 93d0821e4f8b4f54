"""
Robust external force control for piezoelectric micro-positioners.

The ROS-free core (numpy only) lives in this package's modules; :mod:`piezo_force_control.nodes`
holds the thin rclpy adapters around it.
"""

__version__ = '0.1.0'
