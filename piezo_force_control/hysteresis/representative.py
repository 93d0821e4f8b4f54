"""Representative (not identified) hysteresis parameters of a P-615 NanoCube-class stage."""

from __future__ import annotations

import numpy as np
from piezo_force_control.hysteresis.envelope import TanhEnvelope
from piezo_force_control.hysteresis.forward import PrandtlIshlinskii


def representative_model() -> PrandtlIshlinskii:
    """
    Return a representative P-615 NanoCube-class hysteresis model.

    These are representative, not identified, values chosen to reproduce
    the data-sheet class of behaviour of a P-615 NanoCube-type stage:

    * stroke about 420 um over -20 V .. 120 V on the major loop,
    * major-loop hysteresis width about 12.5 % of the stroke,
    * mildly asymmetric loop: envelope rate 0.005 1/V, center 45 V,
    * 14 operators, thresholds ``r_i = 5 i V`` (gamma-space), weights
      ``p_i`` proportional to a smoothly decaying density
      ``exp(-r_i / 25 V)``, plus a larger linear weight ``p_0``,
    * offset such that ``H(-20 V) = 0`` on the initial loading curve from a
      demagnetised state at -20 V.

    Identify the real stage with :func:`identify` before relying on the
    numbers.
    """
    n = 14
    step = 5.0
    r = np.arange(n) * step
    p = np.zeros(n)
    p[0] = 2.05e-6
    p[1:] = 0.385e-6 * np.exp(-r[1:] / 25.0)
    env = TanhEnvelope(0.005, 45.0)
    q = -float(np.sum(p)) * float(env(-20.0))
    return PrandtlIshlinskii(tuple(float(x) for x in r), tuple(float(x) for x in p), q, env)
