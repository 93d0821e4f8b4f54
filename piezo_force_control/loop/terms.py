"""
The observer's terms as the control loop keeps them: by stamp, and held or continued in real time.

The observer answers step k with :class:`~piezo_force_control.estimation.observer.EstimateTerms`
stamped t_k, which give ``d_hat[k+1] = offset + gain v_hat[k+1]`` at the next step. In lockstep
a step waits for the terms of the step before; in real time they may come late or not at all,
and the loop goes on with the newest it has (:meth:`TermsBook.held`).
"""

from __future__ import annotations

import math

from piezo_force_control.estimation.observer import EstimateTerms
from piezo_force_control.estimation.observer_zoh import continue_terms
from piezo_force_control.model import ActuatorModel, Measurement
from piezo_force_control.zoh import ZohDesign

HELD_VELOCITIES = 1000
"""Real time: how many recent samples' velocity estimates are kept for late terms."""


class TermsBook:
    """
    The terms received, by stamp, and the samples since the newest (for holding them).

    Parameters
    ----------
    model : ActuatorModel
        Identified m, c, k (the ZOH model that continues terms).
    period : float
        Control period (s).

    """

    def __init__(self, model: ActuatorModel, period: float) -> None:
        self.period = period
        self._terms: dict[int, EstimateTerms] = {}
        self._newest: EstimateTerms | None = None
        self._newest_stamp = -1  # ns: the step the newest terms integrated
        # real time: answered stamp -> (stamp, estimates) of the sample after it
        self._after: dict[int, tuple[int, Measurement]] = {}
        self._zoh = ZohDesign(model, period)
        self._continued: tuple[int, EstimateTerms] | None = None  # (step stamp, its terms)

    def set_model(self, model: ActuatorModel) -> None:
        """Continue terms on a new identified model from now on."""
        self._zoh = ZohDesign(model, self.period)

    def put(self, stamp: int, terms: EstimateTerms, answered: int | None) -> None:
        """
        Keep the terms computed from the step stamped ``stamp`` (ns).

        Terms older than the step answered last (``answered``) are of no use and dropped;
        non-finite terms are kept for their step but never become the newest held.
        """
        if answered is not None and stamp < answered:
            return
        self._terms[stamp] = terms
        finite = math.isfinite(terms.offset) and math.isfinite(terms.velocity_gain)
        if self._newest is None or finite:
            self._newest, self._newest_stamp = terms, stamp
            for old in [s for s in self._after if s < stamp]:
                del self._after[old]
        for old in [s for s in self._terms if answered is not None and s < answered]:
            del self._terms[old]

    def of(self, stamp: int | None) -> EstimateTerms | None:
        """Return the terms computed from the step stamped ``stamp`` (ns), if they are in."""
        return None if stamp is None else self._terms.get(stamp)

    def drop_before(self, stamp: int) -> None:
        """Forget the terms of steps older than ``stamp`` (ns): that step is being taken."""
        for old in [s for s in self._terms if s < stamp]:
            del self._terms[old]

    def sample_after(self, previous: int, stamp: int, sample: Measurement) -> None:
        """Real time: note the estimates of the sample ``stamp`` after step ``previous``."""
        self._after[previous] = (stamp, sample)
        if len(self._after) > HELD_VELOCITIES:  # no terms for that long: bounded
            del self._after[next(iter(self._after))]

    def held(self) -> EstimateTerms | None:
        """
        Real time, the terms of the step before not in yet: continued, or the newest held.

        Terms stamped t_j give ``d_hat[j+1] = offset + gain v_hat[j+1]``, affine in the
        velocity of the sample after j only; evaluated at a later sample's velocity they
        would add ``gain (v_hat[k] - v_hat[j+1])`` (``gain ~ L m``-sized: large). Terms of the
        ZOH observer (a finite ``weight``) are continued over the samples since, with the
        efforts the stage reported applying (:func:`~.observer_zoh.continue_terms`, the
        observer's own recursion on the same estimates: the terms the observer will send);
        otherwise, or where a sample carries no report, the estimate at j + 1 is held.
        """
        newest = self._newest
        after = self._after.get(self._newest_stamp)
        if newest is None or after is None:
            return newest
        terms = newest
        continued = self._continued  # go on from the last continued step, not from j again
        if continued is not None and continued[0] > self._newest_stamp:
            following = self._after.get(continued[0])
            if following is not None:
                terms, after = continued[1], following
        zoh = self._zoh.at(self.period)
        while True:
            stamp, sample = after
            estimate = terms.at(sample.velocity)
            following = self._after.get(stamp)
            if following is None:  # sample is this step's: terms hold d_hat at it
                return terms
            if not (math.isfinite(terms.weight) and math.isfinite(sample.applied_effort)):
                return EstimateTerms(estimate, 0.0, 0.0)  # cannot continue: hold d_hat
            terms = continue_terms(estimate, terms.weight, zoh, sample, sample.applied_effort)
            self._continued = (stamp, terms)
            after = following
