"""Evaluation: time traces, metrics, bag I/O, figures and the report."""
