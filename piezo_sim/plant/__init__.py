"""The simulated stage: the plant, its sensors and disturbances, its node and parameters."""
