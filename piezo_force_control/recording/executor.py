"""
The recorder's executor: wait on and take from just the recorded subscriptions (rclpy).

rclpy's ``SingleThreadedExecutor`` rebuilds its wait set from every entity of the node
(subscriptions, their QoS event handlers, parameter services, timers) on each wake-up and
dispatches one callback per message: about 0.25 ms of CPU per wake-up and 55-80 us per
message, so at most about 2,000 lockstep steps/s of 9 messages with no CPU left.
rclpy (Jazzy) has no public API to wait on some subscriptions only or to take a message
without a callback, so this module uses two private ones, and only this module;
``test/test_recording.py`` (``test_rclpy_*``) fails if they change:

* ``rclpy_implementation.WaitSet`` (``rclpy.impl.implementation_singleton``): the C wait set,
  with ``clear_entities``, ``add_subscription(handle)``, ``wait(timeout_ns)`` and
  ``get_ready_entities('subscription')`` (the ready handles' ``pointer`` values);
* ``Subscription.handle.take_message(msg_type, raw)``: one queued message as ``(bytes, info)``
  (``info``: ``source_timestamp``, ``publication_sequence_number``, ...) or None.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
import functools
import time
from typing import Any, Protocol

from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
from rclpy.subscription import Subscription


def taker(subscription: Subscription) -> Callable[[], tuple[bytes, dict] | None]:
    """
    Return a function that takes one queued message of a ``raw=True`` subscription.

    It returns ``(CDR bytes, message info dict)`` or None when the queue is empty. Private
    rclpy API (module docstring). No ``with handle``: the caller keeps the subscription
    alive while it uses the function.
    """
    return functools.partial(subscription.handle.take_message, subscription.msg_type, True)


class SubscriptionWaitSet:
    """
    A wait set of a fixed list of subscriptions (private rclpy API, module docstring).

    Parameters
    ----------
    subscriptions : sequence of Subscription
        The subscriptions, alive while this is used.
    context : Context
        Their context.

    """

    def __init__(self, subscriptions: Sequence[Subscription], context: Context) -> None:
        self._subscriptions = list(subscriptions)
        self._indices = {s.handle.pointer: i for i, s in enumerate(self._subscriptions)}
        self._wait_set = _rclpy.WaitSet(len(self._subscriptions), 0, 0, 0, 0, 0, context.handle)

    def wait(self, timeout: float) -> list[int]:
        """Wait up to ``timeout`` (s) for messages; return the ready subscriptions' indices."""
        wait_set = self._wait_set
        wait_set.clear_entities()
        for subscription in self._subscriptions:  # alive while used: no `with handle`
            wait_set.add_subscription(subscription.handle)
        wait_set.wait(int(timeout * 1e9))
        indices = self._indices
        return sorted(indices[p] for p in wait_set.get_ready_entities('subscription')
                      if p in indices)


class Pump(Protocol):
    """What :class:`RecorderExecutor` needs of the recorder node."""

    context: Context
    recording_subscriptions: list[Subscription]
    batch_delay: float

    def pump(self, indices: Sequence[int] | None = None) -> int:
        """Take queued messages (of ``indices`` only, if given); return how many."""


class RecorderExecutor(SingleThreadedExecutor):
    """
    A ``SingleThreadedExecutor`` that spends its time on the recorder's subscriptions.

    It runs a full ``spin_once`` (timers, services, callbacks) only every ``full_period``
    seconds; in between it waits on a :class:`SubscriptionWaitSet` of the recorded
    subscriptions (at most until the next full spin, so a shutdown is seen within
    ``full_period``) and lets the recorder take what they hold. With ``batch_delay`` > 0 it
    sleeps that long (s) after a wake-up, so that one wake-up takes a whole step.
    ``rclpy.spin(node, executor=RecorderExecutor(node))`` runs it.

    Parameters
    ----------
    recorder : Pump
        The node whose subscriptions the fast path serves.
    full_period : float
        Wall time (s) between two full ``spin_once`` calls.

    """

    def __init__(self, recorder: Any, full_period: float = 0.02) -> None:
        super().__init__(context=recorder.context)
        self._recorder: Pump = recorder
        self._full_period = full_period
        self._next_full = 0.0
        self._wait_set = SubscriptionWaitSet(recorder.recording_subscriptions, recorder.context)

    def spin_once(self, timeout_sec: float | None = None) -> None:
        """Run one full spin when it is due; otherwise wait for messages and take them."""
        now = time.monotonic()
        recorder = self._recorder
        if now >= self._next_full:
            self._next_full = now + self._full_period
            super().spin_once(timeout_sec=0.0)
            recorder.pump()  # whatever the full spin left
            return
        wait = self._next_full - now
        if timeout_sec is not None and timeout_sec >= 0.0:
            wait = min(wait, timeout_sec)
        ready = self._wait_set.wait(wait)
        if not ready:
            return
        if recorder.batch_delay > 0.0 and time.monotonic() < self._next_full:
            time.sleep(recorder.batch_delay)  # the rest of the step: one wake-up for all
            recorder.pump()
        else:
            recorder.pump(ready)
