"""Studies on the simulator: tunings, rate and sensitivity sweeps, robustness."""
