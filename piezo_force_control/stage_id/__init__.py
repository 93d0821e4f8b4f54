"""Stage identification from recordings (``identify``): hysteresis, m, c, k, environment."""
