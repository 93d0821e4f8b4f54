"""Monte Carlo robustness studies of the force controllers (``robustness`` command)."""
