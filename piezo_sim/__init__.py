"""Stand-in for the hardware: the piezo stage, its environment and disturbance sources."""
