"""
The simulator side: the simulated stage, offline runs, bringup, studies and reports.

Importing the package registers the plant's parameter table and the ``sim/*`` topics with the
control side (:mod:`piezo_sim.extension`), as the entry point does in an installed tree.
"""

from piezo_sim.extension import register as _register

_register()
