"""
The simulator as an extension of the control side (``piezo_force_control.extensions``).

:func:`register` is the entry point of group ``piezo_force_control.extensions`` (setup.py):
it adds the ``plant_sim`` parameter table and the ``sim/*`` ground-truth topics.
"""

from __future__ import annotations


def register() -> None:
    """Register the plant's parameter table and the ground-truth topics."""
    from piezo_sim.plant import params as plant_params, topics as sim_topics
    plant_params.register()
    sim_topics.register()
