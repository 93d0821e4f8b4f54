"""Thin rclpy adapters around the core: messages in, ``step`` of a core object, messages out."""
