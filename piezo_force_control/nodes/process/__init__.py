"""How a node process runs: its executor and stop (spin), real-time setup, composition."""
