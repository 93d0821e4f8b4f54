"""The messages of the system: topic names and types, and the per-step CDR bytes."""
