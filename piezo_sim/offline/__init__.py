"""Offline runs: the lockstep runner, the real-time twin and the paper's scenarios."""
