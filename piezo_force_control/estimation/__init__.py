"""Estimation: the state estimator and the disturbance observer forms."""
