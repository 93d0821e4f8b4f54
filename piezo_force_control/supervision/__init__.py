"""Supervision of the loop: safety latch, contact, the model check, the slew limit."""
