"""The names of the control laws, as the ``mode`` parameter spells them (the one list)."""

MODES = ('proposed', 'impedance', 'pi', 'adrc', 'proposed_discrete', 'proposed_2dof')
"""Paper's robust law, impedance only, PI baseline, ADRC baseline, discrete delay-aware
form, its two-degree-of-freedom variant for force tasks."""
