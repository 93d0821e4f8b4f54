"""``commission``: from an unknown stage to tuned, validated gains in one params file."""
