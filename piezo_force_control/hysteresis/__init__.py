"""
Generalized Prandtl-Ishlinskii hysteresis of a piezoelectric stage (paper eqs. 30-32).

The model maps the amplifier output voltage ``v`` (V) to the actuator displacement ``y`` (m).
It is the composition of a static, strictly increasing *envelope* (input) function ``gamma``
and a classical Prandtl-Ishlinskii (PI) operator ``Pi``::

    H = Pi o gamma,        y(t) = q + sum_i p_i F_{r_i}[gamma(v)](t)

where ``F_r`` is the play (backlash) operator with threshold ``r`` (V, in gamma-space),
``p_i`` are the weights (m/V) and ``q`` is an offset (m).  Because the same envelope acts on
ascending and descending branches, the loops are asymmetric in ``v`` while the inverse stays
analytic::

    H^-1 = gamma^-1 o Pi^-1

with ``Pi^-1`` again a PI operator (Kuhnen's inverse) whose thresholds and weights follow in
closed form from ``r_i`` and ``p_i``.

Modules (one job each; every public name is re-exported here)
-------------------------------------------------------------
operators
    :func:`play`, one step of the play operator; :func:`play_bank` over a history.
envelope
    :class:`TanhEnvelope`, ``gamma(v) = c + tanh(a (v - c)) / a`` and its inverse.
forward
    :class:`PrandtlIshlinskii` (``v -> y``) and :class:`HysteresisState` (a model with its
    play state, e.g. a simulated stage's true hysteresis).
loops
    Closed-form major-loop facts: branches, stroke, width, slope bounds.
inverse
    :class:`InversePrandtlIshlinskii`, Kuhnen's analytic inverse (``y -> v``).
compensator
    :class:`HysteresisCompensator`, the stateful feedforward ``v = H^-1(T / k)`` a controller
    runs once per period, with the amplifier clamp.
identification
    :func:`identify` and :class:`FitReport`: a model from measured ``(v, y)`` data.
params_io
    :func:`to_params`, :func:`from_params`, and the one writer / reader of the params YAML.
representative
    :func:`representative_model`, representative (not identified) P-615-class parameters.
validation
    The checks (one validation of a model's parameters).

All quantities are SI: voltages in V, displacements in m, weights in m/V.  ROS-free: numpy,
scipy (identification) and PyYAML (file I/O).
"""

from piezo_force_control.hysteresis.compensator import CompensationResult, HysteresisCompensator
from piezo_force_control.hysteresis.envelope import TanhEnvelope
from piezo_force_control.hysteresis.forward import HysteresisState, PrandtlIshlinskii
from piezo_force_control.hysteresis.identification import FitReport, identify
from piezo_force_control.hysteresis.inverse import InversePrandtlIshlinskii
from piezo_force_control.hysteresis.operators import play, play_bank
from piezo_force_control.hysteresis.params_io import (from_params, load_yaml, PARAM_PREFIX,
                                                      save_yaml, to_params, write_params_file)
from piezo_force_control.hysteresis.representative import representative_model

__all__ = [
    'play',
    'play_bank',
    'TanhEnvelope',
    'PrandtlIshlinskii',
    'HysteresisState',
    'InversePrandtlIshlinskii',
    'HysteresisCompensator',
    'CompensationResult',
    'FitReport',
    'identify',
    'to_params',
    'from_params',
    'save_yaml',
    'load_yaml',
    'write_params_file',
    'representative_model',
    'PARAM_PREFIX',
]
